// cg convert IN OUT.h5md: any trajectory cg reads, written as H5MD.
#include "command.hpp"
#include "options.hpp"

#include "core/staged_file.hpp"
#include "io/h5md.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <iostream>

namespace cg::cli {

Command convert_command() {
    struct Options {
        std::string input, output;
        InputOptions in;
        int dimension = 3;
    };
    return {"convert", "Write a trajectory (or selected frames of it) as H5MD",
            [](CLI::App& app, const Common& common) {
                auto o = std::make_shared<Options>();
                app.add_option("input", o->input, "Trajectory to read")
                    ->required()
                    ->check(CLI::ExistingFile);
                app.add_option("output", o->output, "H5MD file to write (replaced if it exists)")
                    ->required();
                app.add_option("--dimension", o->dimension, "Write 2 or 3 components")
                    ->check(CLI::IsMember({2, 3}));
                o->in.add_to(app);
                return [o, &common, &app]() -> int {
                    const InputOptions in = o->in.given();
                    auto reader = in.open({o->input}, common);
                    const std::filesystem::path out(o->output);
                    if (out.extension() != ".h5md" && out.extension() != ".h5")
                        warn(common, o->output + ": cg convert writes H5MD (name it .h5md)");
                    if (!out.parent_path().empty())
                        std::filesystem::create_directories(out.parent_path());
                    StagedFiles staged;
                    std::size_t n = 0;
                    try {
                        const std::string tmp = staged.stage(o->output, {o->input});
                        io::SelectedFrames frames(*reader, in.frames());
                        std::unique_ptr<io::H5mdWriter> writer;
                        Frame f;

                        while (frames.next(f)) {
                            // A file with neither times nor steps (a gro without "t=") is numbered
                            // by frame when the user gives a time step.
                            if (!f.time && f.step < 0 && in.timestep > 0) {
                                f.step = static_cast<std::int64_t>(frames.index());
                                f.time = static_cast<double>(f.step) * in.timestep;
                            }
                            if (!f.time)
                                throw InputError(
                                    fmt::format("{}: frame {} has no time; give --timestep",
                                                o->input, frames.index()));
                            if (!writer) {
                                // The units are known once the first frame is read (a LAMMPS
                                // dump's ITEM: UNITS).
                                io::H5mdWriteOptions wo;
                                const auto& u = reader->info();
                                wo.length_unit = u.length_unit;
                                wo.time_unit = u.time_unit;
                                wo.velocity_unit = u.velocity_unit;
                                wo.force_unit = u.force_unit;
                                wo.dimension = o->dimension;
                                writer = std::make_unique<io::H5mdWriter>(tmp, wo);
                            }
                            writer->write(f);
                            ++n;
                        }
                        if (n == 0)
                            throw InputError(fmt::format(
                                "{}: no frame selected (the file has {} frames): nothing written",
                                o->input, reader->frame_count()));
                        writer->close();
                        staged.commit();
                    } catch (const FileError& e) {
                        throw Error(staged.final_names(e.what()));
                    }
                    if (o->dimension == 2)
                        warn(common, o->output + ": a 2-D H5MD file, as the H5MD specification "
                                                 "allows; MDAnalysis 2.x reads only 3-D boxes "
                                                 "(write 3 components for it)");
                    if (common.json)
                        std::cout << nlohmann::json{{"input", o->input},
                                                    {"output", o->output},
                                                    {"frames", n}}
                                         .dump(2)
                                  << "\n";
                    else
                        fmt::print("{}: {} frames written\n", o->output, n);
                    return 0;
                };
            },
            false};
}

} // namespace cg::cli
