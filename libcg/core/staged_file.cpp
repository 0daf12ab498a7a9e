#include "core/staged_file.hpp"

#include "core/error.hpp"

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
    for (const auto& [tmp, final] : files_) {
        std::error_code ec;
        fs::rename(tmp, final, ec);
        if (ec) throw FileError(final, "cannot move the finished file into place: " + ec.message());
    }
    files_.clear();
}

} // namespace cg
