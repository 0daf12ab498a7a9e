// cg options [NAME]: every estimator's options as its descriptor declares them (the scene key,
// the command line's flag, the value it takes, the default), as text, a Markdown table (the
// guide's tables are these) or JSON.
#include "command.hpp"
#include "options.hpp"

#include "core/error.hpp"
#include "estimators/descriptor.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <iostream>

namespace cg::cli {

Command options_command() {
    struct Options {
        std::string name;
        bool markdown = false;
    };
    return {"options",
            "The options of each estimator: scene key, command-line flag, value and default "
            "(the one declaration the command line, scenes and Python share)",
            [](CLI::App& app, const Common& common) {
                auto o = std::make_shared<Options>();
                app.add_option("name", o->name,
                               "A section: input, variable, or an estimator (histogram, "
                               "canonical, drift, average, kramers_moyal, propagator, "
                               "green_kubo, kinetics, modes); default: all");
                app.add_flag("--markdown", o->markdown, "Markdown tables, as the guide has them");
                return [o, &common]() -> int {
                    std::vector<const estimators::Descriptor*> list;
                    const auto all = all_descriptors();
                    for (const auto* d : all)
                        if (o->name.empty() || d->name == o->name) list.push_back(d);
                    if (list.empty()) {
                        std::vector<std::string> names;
                        for (const auto* e : all)
                            names.push_back(e->name);
                        throw InputError(fmt::format("no section '{}' (one of {})", o->name,
                                                     fmt::join(names, ", ")));
                    }
                    if (common.json) {
                        nlohmann::json out = nlohmann::json::object();
                        for (const auto* d : list) {
                            auto& e = out[d->name];
                            e["summary"] = d->summary;
                            e["in_scenes"] = d->in_scenes;
                            e["options"] = nlohmann::json::array();
                            for (const auto& s : d->options)
                                e["options"].push_back({{"key", s.key},
                                                        {"flag", s.cli_flag()},
                                                        {"type", estimators::type_name(s.type)},
                                                        {"value", s.expects()},
                                                        {"default", s.default_value},
                                                        {"default_text", s.default_text()},
                                                        {"unset", s.default_unset()},
                                                        {"unit", s.unit},
                                                        {"required", s.required},
                                                        {"help", s.help}});
                        }
                        std::cout << out.dump(2) << "\n";
                        return 0;
                    }
                    for (std::size_t i = 0; i < list.size(); ++i) {
                        const auto* d = list[i];
                        if (i) std::cout << "\n";
                        if (o->markdown) {
                            std::cout << d->markdown();
                            continue;
                        }
                        std::cout << (d->in_scenes ? "[" + d->name + "]" : "cg " + d->name) << "  "
                                  << d->summary << "\n";
                        for (const auto& s : d->options)
                            std::cout << fmt::format("  {:<18} {:<22} default {}\n      {}{}\n",
                                                     s.key, s.cli_flag(), s.default_text(), s.help,
                                                     s.unit.empty() ? "" : " (" + s.unit + ")");
                    }
                    return 0;
                };
            },
            false};
}

} // namespace cg::cli
