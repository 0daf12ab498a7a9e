// Outputs that appear whole or not at all: a file is written under a temporary name beside its
// final one and renamed over it only when complete, so a kill, a full disk or an error leaves the
// previous file (or none) and never half of a new one.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace cg {

class StagedFiles {
  public:
    StagedFiles() = default;
    StagedFiles(const StagedFiles&) = delete;
    StagedFiles& operator=(const StagedFiles&) = delete;
    /// Removes the temporary files of a set that was not committed.
    ~StagedFiles();

    /// The temporary path to write `path` to (".NAME.cg-PID" in the same folder; those of killed
    /// runs are removed). Throws
    /// FileError when `path` is one of `inputs` (the same file, by any name) or a folder.
    std::string stage(const std::string& path, const std::vector<std::string>& inputs = {});
    /// Renames every staged file over its final path, the last one staged (the seal, such as a
    /// report listing the others) last, after removing its old version. Throws FileError.
    void commit();
    /// `message` with each temporary path replaced by its final one (for errors users read).
    std::string final_names(std::string message) const;

  private:
    /// Removes the temporary versions of `path` that runs no longer alive left behind.
    static void remove_stale(const std::filesystem::path& path);
    std::vector<std::pair<std::string, std::string>> files_; ///< (temporary, final)
};

/// Throws FileError when `output` names the same file as one of `inputs`.
void refuse_input_as_output(const std::string& output, const std::vector<std::string>& inputs);

} // namespace cg
