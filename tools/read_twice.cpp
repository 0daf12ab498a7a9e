// The helpers of read_twice.hpp.
#include "read_twice.hpp"

namespace cg::cli {

std::vector<std::pair<std::uintmax_t, std::filesystem::file_time_type>>
file_states(const std::vector<std::string>& files) {
    std::vector<std::pair<std::uintmax_t, std::filesystem::file_time_type>> out;
    for (const auto& f : files) {
        std::error_code e1, e2;
        out.emplace_back(std::filesystem::file_size(f, e1),
                         std::filesystem::last_write_time(f, e2));
    }
    return out;
}

void check_unchanged(
    const std::vector<std::string>& files,
    const std::vector<std::pair<std::uintmax_t, std::filesystem::file_time_type>>& before) {
    const auto now = file_states(files);
    for (std::size_t k = 0; k < files.size(); ++k) {
        const bool shorter = now[k].first < before[k].first,
                   rewritten = now[k].first == before[k].first && now[k].second != before[k].second;
        if (shorter || rewritten)
            throw InputError(fmt::format(
                "{}: the file {} between cg's two readings of it (a large series is read twice): "
                "run cg again on the file as it is now, or on a copy that stays",
                files[k], shorter ? "became shorter" : "was written again"));
    }
}

bool may_read_twice(const VariableOptions& var, const std::vector<std::string>& files,
                    const InputOptions& in, bool shared) {
    const auto* ranks = parallel::ranks();
    return (shared || !(ranks && ranks->parallel())) && in.format != "lammps-run" &&
           var.streams(files, in);
}

} // namespace cg::cli
