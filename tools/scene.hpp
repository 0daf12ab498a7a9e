// Scene files (TOML) of cg analyze and cg simulate: sections and keys checked against a list
// (unknown ones, and values of the wrong type, are errors naming the key and its line), typed
// getters, paths relative to the scene's folder.
#pragma once

#include "core/error.hpp"
#include "core/strings.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace cg::cli {

namespace fs = std::filesystem;

class Scene {
  public:
    /// Parses `path`; `known` lists the sections and their keys, `required` the section that
    /// must be there.
    Scene(const std::string& path, const std::map<std::string, std::set<std::string>>& known,
          const std::string& required)
        : path_(path) {
        try {
            root_ = toml::parse_file(path);
        } catch (const toml::parse_error& e) {
            throw FormatError(Place{path, -1, static_cast<std::int64_t>(e.source().begin.line), -1},
                              std::string(e.description()));
        }
        dir_ = fs::path(path).parent_path();
        std::vector<std::string> sections;
        for (const auto& [k, v] : known)
            sections.push_back(k);
        for (auto&& [key, node] : root_) {
            std::string k(key.str());
            auto it = known.find(k);
            if (it == known.end())
                fail(node, fmt::format("unknown section [{}] (did you mean [{}]?)", k,
                                       nearest(k, sections)));
            if (!node.is_table()) fail(node, fmt::format("'{}' must be a section [{}]", k, k));
            std::vector<std::string> keys(it->second.begin(), it->second.end());
            for (auto&& [sub, subnode] : *node.as_table()) {
                std::string s(sub.str());
                if (!it->second.count(s))
                    fail(subnode, fmt::format("unknown key '{}' in [{}] (did you mean '{}'?)", s, k,
                                              nearest(s, keys)));
            }
        }
        if (!root_.contains(required))
            throw InputError(fmt::format("{}: the scene needs a [{}] section", path, required));
    }

    bool has(const char* section) const { return root_.contains(section); }
    bool has(const char* section, const char* key) const {
        return static_cast<bool>(root_[section][key]);
    }

    template <class T> std::optional<T> get(const char* section, const char* key) const {
        auto node = root_[section][key];
        if (!node) return std::nullopt;
        if constexpr (std::is_same_v<T, double>) {
            if (auto v = node.value<double>()) return *v;
        } else if constexpr (std::is_same_v<T, std::size_t>) {
            if (auto v = node.value<std::int64_t>(); v && *v >= 0)
                return static_cast<std::size_t>(*v);
            if (auto v = node.value<std::int64_t>())
                fail(*node.node(),
                     fmt::format("[{}] {} = {}: a whole number of at least 0", section, key, *v));
        } else {
            if (auto v = node.template value<T>()) return *v;
        }
        fail(*node.node(), fmt::format("[{}] {} has the wrong type", section, key));
    }

    // A negative whole number where a count is expected: say so rather than "wrong type".
    void negative(const toml::node& n, const char* section, const char* key) const {
        if (auto v = n.value<std::int64_t>(); v && *v < 0)
            fail(n, fmt::format("[{}] {} = {}: a whole number of at least 0", section, key, *v));
    }

    template <class T> std::vector<T> list(const char* section, const char* key) const {
        std::vector<T> out;
        auto node = root_[section][key];
        if (!node) return out;
        if (auto arr = node.as_array()) {
            for (auto&& el : *arr) {
                auto v = el.template value<T>();
                if (!v) {
                    negative(el, section, key);
                    fail(el, fmt::format("[{}] {} must be a list of {}", section, key,
                                         std::is_same_v<T, std::string> ? "strings" : "numbers"));
                }
                out.push_back(*v);
            }
            return out;
        }
        if (auto v = node.template value<T>()) return {*v};
        if constexpr (std::is_same_v<T, std::size_t>) negative(*node.node(), section, key);
        fail(*node.node(), fmt::format("[{}] {} has the wrong type", section, key));
    }

    /// A list of lists of numbers (e.g. invariants = [[1, 1, 1]]).
    std::vector<std::vector<double>> matrix(const char* section, const char* key) const {
        std::vector<std::vector<double>> out;
        auto node = root_[section][key];
        if (!node) return out;
        auto arr = node.as_array();
        if (!arr) fail(*node.node(), fmt::format("[{}] {} must be a list of lists", section, key));
        for (auto&& row : *arr) {
            auto inner = row.as_array();
            if (!inner)
                fail(row, fmt::format("[{}] {} must be a list of lists of numbers", section, key));
            std::vector<double> v;
            for (auto&& el : *inner) {
                auto x = el.value<double>();
                if (!x) fail(el, fmt::format("[{}] {}: not a number", section, key));
                v.push_back(*x);
            }
            out.push_back(std::move(v));
        }
        return out;
    }

    /// The value of a key as JSON (numbers, strings, booleans and lists of them) with its line,
    /// or none when the key is not there.
    std::optional<std::pair<nlohmann::json, std::int64_t>> json_value(const char* section,
                                                                      const char* key) const {
        auto node = root_[section][key];
        if (!node) return std::nullopt;
        return std::pair{to_json(*node.node(), section, key),
                         static_cast<std::int64_t>(node.node()->source().begin.line)};
    }

    /// A path in the scene, relative to the scene file's folder.
    std::string file(const std::string& p) const {
        return fs::path(p).is_absolute() || dir_.empty() ? p : (dir_ / p).string();
    }
    const std::string& path() const { return path_; }
    std::string dump() const {
        std::ostringstream s;
        s << toml::json_formatter{root_};
        return s.str();
    }

  private:
    nlohmann::json to_json(const toml::node& n, const char* section, const char* key) const {
        if (auto v = n.value_exact<std::int64_t>()) return *v;
        if (auto v = n.value_exact<double>()) return *v;
        if (auto v = n.value_exact<bool>()) return *v;
        if (auto v = n.value_exact<std::string>()) return *v;
        if (auto arr = n.as_array()) {
            nlohmann::json out = nlohmann::json::array();
            for (auto&& el : *arr)
                out.push_back(to_json(el, section, key));
            return out;
        }
        fail(n, fmt::format("[{}] {} has the wrong type (a number, text, true/false or a list)",
                            section, key));
    }
    [[noreturn]] void fail(const toml::node& node, const std::string& why) const {
        throw InputError(fmt::format("{}, line {}: {}", path_, node.source().begin.line, why));
    }
    std::string path_;
    fs::path dir_;
    toml::table root_;
};

} // namespace cg::cli
