#include "core/staged_file.hpp"

#include "core/error.hpp"

#include <cerrno>
#include <csignal>
#include <filesystem>
#include <system_error>

#include <unistd.h>

namespace cg {

namespace fs = std::filesystem;

void refuse_input_as_output(const std::string& output, const std::vector<std::string>& inputs) {
    std::error_code ec;
    for (const auto& in : inputs)
        if (fs::equivalent(in, output, ec))
            throw FileError(output, "is an input of this run: cg does not write over its input");
}

StagedFiles::~StagedFiles() {
    std::error_code ec;
    for (const auto& f : files_)
        fs::remove(f.first, ec);
}

std::string StagedFiles::stage(const std::string& path, const std::vector<std::string>& inputs) {
    refuse_input_as_output(path, inputs);
    const fs::path p(path);
    if (p.filename().empty() || fs::is_directory(p))
        throw FileError(path, "is a folder: give a file name (a prefix such as out/run)");
    // Built by appending: GCC 12 warns (-Wrestrict, falsely) on "." + std::string.
    std::string name(1, '.');
    name.append(p.filename().string()).append(".cg-");
    name.append(std::to_string(static_cast<long>(::getpid())));
    const auto tmp = p.parent_path() / name;
    remove_stale(p);
    files_.emplace_back(tmp.string(), path);
    return tmp.string();
}

std::string StagedFiles::final_names(std::string message) const {
    for (const auto& [tmp, final] : files_)
        for (auto at = message.find(tmp); at != std::string::npos; at = message.find(tmp, at))
            message.replace(at, tmp.size(), final);
    return message;
}

void StagedFiles::commit() {
    // The last file of a set is its seal: the old one goes first and the new one comes last, so
    // that whenever the seal exists every file it lists is from its run (a kill between two
    // renames leaves no seal, not an old seal beside new files).
    std::error_code ec;
    if (files_.size() > 1) {
        fs::remove(files_.back().second, ec);
        if (ec)
            throw FileError(files_.back().second, "cannot replace the old file: " + ec.message());
    }
    for (const auto& [tmp, final] : files_) {
        fs::rename(tmp, final, ec);
        if (ec) throw FileError(final, "cannot move the finished file into place: " + ec.message());
    }
    files_.clear();
}

void StagedFiles::remove_stale(const fs::path& path) {
    // ".NAME.cg-PID" (and ".NAME.cg-PID.SUFFIX") left by a run that was killed: removed when no
    // process PID runs.
    std::string lead(1, '.'); // appended: GCC 12 warns (-Wrestrict, falsely) on "." + string
    lead.append(path.filename().string()).append(".cg-");
    std::error_code ec;
    const fs::path dir = path.parent_path().empty() ? fs::path(".") : path.parent_path();
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.size() <= lead.size() || name.compare(0, lead.size(), lead) != 0) continue;
        // PID, or PID.SUFFIX for a helper file beside it (the script gnuplot runs).
        const std::string rest = name.substr(lead.size());
        const std::string digits = rest.substr(0, rest.find('.'));
        if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos ||
            digits.size() > 9)
            continue;
        const long pid = std::stol(digits);
        if (pid > 0 && ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) {
            std::error_code rm;
            fs::remove(it->path(), rm);
        }
    }
}

} // namespace cg
