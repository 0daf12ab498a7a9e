// One progress line on stderr while a long read runs: frames, MB/s, percent and ETA when the
// file's size is known. Only on a terminal, and not with --quiet; cleared when done.
#pragma once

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
        : what_(std::move(what)), on_(!common.quiet && !common.json && isatty(STDERR_FILENO)),
          start_(std::chrono::steady_clock::now()), last_(start_) {}
    ~ProgressLine() {
        if (shown_) fmt::print(stderr, "\r{:<{}}\r", "", width_);
    }
    ProgressLine(const ProgressLine&) = delete;
    ProgressLine& operator=(const ProgressLine&) = delete;

    void operator()(std::size_t frames, std::uint64_t done, std::uint64_t total) {
        if (!on_) return;
        const auto now = std::chrono::steady_clock::now();
        const double since = std::chrono::duration<double>(now - last_).count();
        const double elapsed = std::chrono::duration<double>(now - start_).count();
        if (since < 0.25 || elapsed < 0.5) return; // nothing for short runs
        last_ = now;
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
        width_ = std::max(width_, line.size());
        fmt::print(stderr, "\r{:<{}}", line, width_);
        std::fflush(stderr);
        shown_ = true;
    }

  private:
    std::string what_;
    bool on_, shown_ = false;
    std::size_t width_ = 0;
    std::chrono::steady_clock::time_point start_, last_;
};

} // namespace cg::cli
