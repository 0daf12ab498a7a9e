// GROMACS .trr trajectories, decoded by cg (XDR).
#pragma once

#include "io/reader.hpp"

#include <memory>
#include <string_view>

namespace cg::io {

std::unique_ptr<Reader> open_trr(const std::string& path, ReadOptions options);
bool sniff_trr(std::string_view head);

} // namespace cg::io
