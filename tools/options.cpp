#include "options.hpp"

namespace cg::cli {

void InputOptions::add_to(CLI::App& app) {
    app.add_option("--format", format, "Input format, when the file's name and content do not tell");
    app.add_option("--timestep", timestep, "MD time step, for formats that store only steps (time = step x dt)")
        ->check(CLI::PositiveNumber);
    app.add_option("--begin", begin, "First frame (0-based index)");
    app.add_option("--end", end, "Stop before this frame index");
    app.add_option("--stride", selection.stride, "Visit every n-th frame")->check(CLI::PositiveNumber);
    app.add_option("--time-begin", time_begin, "First time to visit (needs frame times)");
    app.add_option("--time-end", time_end, "Last time to visit (needs frame times)");
}

io::FrameSelection InputOptions::frames(const CLI::App& app) const {
    io::FrameSelection s = selection;
    if (app.count("--begin")) s.begin = begin;
    if (app.count("--end")) s.end = end;
    if (app.count("--time-begin")) s.time_begin = time_begin;
    if (app.count("--time-end")) s.time_end = time_end;
    return s;
}

std::unique_ptr<io::Reader> InputOptions::open(const std::string& path, const Common& common) const {
    io::ReadOptions ro;
    if (timestep > 0) ro.timestep = timestep;
    ro.warn = [&common](const std::string& m) { warn(common, m); };
    return io::open(path, format, ro);
}

} // namespace cg::cli
