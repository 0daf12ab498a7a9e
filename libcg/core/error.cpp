#include "core/error.hpp"

#include <fmt/format.h>

namespace cg {

std::string Place::describe() const {
    std::string s = file.empty() ? std::string("<input>") : file;
    if (frame >= 0) s += fmt::format(", frame {}", frame);
    if (line >= 0) s += fmt::format(", line {}", line);
    if (byte >= 0) s += fmt::format(", byte {}", byte);
    return s;
}

FileError::FileError(const std::string& path, const std::string& why)
    : Error(fmt::format("{}: {}", path, why)) {}

FormatError::FormatError(Place place, const std::string& why)
    : Error(fmt::format("{}: {}", place.describe(), why)), place_(std::move(place)) {}

} // namespace cg
