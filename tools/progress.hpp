// One progress line on stderr while a long read runs (frames, MB/s, percent and ETA when the
// file's size is known) or a simulation (steps, percent, ETA). Only on a terminal, and not with
// --quiet; cleared when done.
#pragma once

#include "cli.hpp"
#include "command.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>
#include <unistd.h>

namespace cg::cli {

class ProgressLine {
  public:
    ProgressLine(const Common& common, std::string what)
        : what_(std::move(what)), sink_(progress_sink()),
          on_(!common.quiet && !common.json && isatty(STDERR_FILENO)),
          start_(std::chrono::steady_clock::now()), last_(start_) {}
    ~ProgressLine() {
        if (shown_) fmt::print(stderr, "\r{:<{}}\r", "", width_);
    }
    ProgressLine(const ProgressLine&) = delete;
    ProgressLine& operator=(const ProgressLine&) = delete;

    void operator()(std::size_t frames, std::uint64_t done, std::uint64_t total) {
        if (sink_) {
            const bool end = total > 0 && done >= total;
            if (end && done == reported_) return; // the end once
            if (due(0) || end) {
                reported_ = done;
                done > 0 ? sink_(what_, done, total) : sink_(what_, frames, 0);
            }
            return;
        }
        if (!on_ || !due()) return; // nothing for short runs
        const double elapsed =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
        std::string line = fmt::format("cg: {}: {} frames", what_, frames);
        if (done > 0) {
            const double rate = static_cast<double>(done) / 1e6 / elapsed;
            line += fmt::format(", {:.0f} MB/s", rate);
            if (total >= done && total > 0) {
                const double left = static_cast<double>(total - done) / 1e6 / rate;
                line += fmt::format(", {:.0f} %, ETA {:.0f} s",
                                    100.0 * static_cast<double>(done) / static_cast<double>(total),
                                    left);
            }
        } else {
            line += fmt::format(", {:.0f} frames/s", static_cast<double>(frames) / elapsed);
        }
        show(line);
    }

    /// Steps of a simulation: "step 1200 of 5000, 24 %, ETA 31 s".
    void steps(std::size_t done, std::size_t first, std::size_t total) {
        if (sink_) {
            if (due(0) || done == total) sink_(what_, done, total);
            return;
        }
        if (!on_ || !due()) return;
        const double elapsed =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
        const double rate = static_cast<double>(done - first) / elapsed;
        show(fmt::format("cg: {}: step {} of {}, {:.0f} %, ETA {:.0f} s", what_, done, total,
                         100.0 * static_cast<double>(done) / static_cast<double>(total),
                         rate > 0 ? static_cast<double>(total - done) / rate : 0.0));
    }

  private:
    // At most four lines a second, and none in the first `quiet` seconds.
    bool due(double quiet = 0.5) {
        const auto now = std::chrono::steady_clock::now();
        if (std::chrono::duration<double>(now - last_).count() < 0.25 ||
            std::chrono::duration<double>(now - start_).count() < quiet)
            return false;
        last_ = now;
        return true;
    }
    void show(const std::string& line) {
        width_ = std::max(width_, line.size());
        fmt::print(stderr, "\r{:<{}}", line, width_);
        std::fflush(stderr);
        shown_ = true;
    }

    std::string what_;
    ProgressSink sink_;
    std::uint64_t reported_ = 0; ///< the last `done` given to the sink
    bool on_, shown_ = false;
    std::size_t width_ = 0;
    std::chrono::steady_clock::time_point start_, last_;
};

} // namespace cg::cli
