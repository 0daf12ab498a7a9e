// The explicit list of trajectory formats: names, extensions, magic bytes and factories.
#pragma once

#include "io/reader.hpp"

#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace cg::io {

struct Format {
    std::string name; ///< canonical name, e.g. "lammps-dump"
    std::vector<std::string>
        extensions; ///< without the dot, lower case, e.g. {"dump", "lammpstrj"}
    std::string description;
    /// True when the first bytes of a file (up to 4 KiB, decompressed when gzip) are this format.
    std::function<bool(std::string_view head)> sniff;
    std::function<std::unique_ptr<Reader>(const std::string& path, ReadOptions)> open;
};

class FormatRegistry {
  public:
    /// Adds a format; throws std::logic_error when its name or an extension is taken.
    void add(Format format);
    /// The format of that name, or nullptr.
    const Format* find(std::string_view name) const;
    /// Chooses a format for a file from its content, then its extension; nullptr if none fits.
    const Format* guess(const std::string& path) const;
    /// The known name nearest to `name` (edit distance), for "did you mean" messages.
    std::string nearest(std::string_view name) const;
    const std::vector<Format>& all() const { return formats_; }

  private:
    std::vector<Format> formats_;
};

/// The registry with every format cg reads.
const FormatRegistry& formats();

} // namespace cg::io
