// GROMACS .gro trajectories (text; one or more frames).
#pragma once

#include "io/reader.hpp"

#include <memory>
#include <string_view>

namespace cg::io {

std::unique_ptr<Reader> open_gro(const std::string& path, ReadOptions options);
bool sniff_gro(std::string_view head);

} // namespace cg::io
