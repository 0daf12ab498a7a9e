// LAMMPS text dumps (dump custom and dump atom styles, plain or gzip-compressed).
#pragma once

#include "io/reader.hpp"

#include <memory>
#include <string_view>

namespace cg::io {

std::unique_ptr<Reader> open_lammps_dump(const std::string& path, ReadOptions options);
/// True when the first bytes look like a LAMMPS dump (an "ITEM: " line first).
bool sniff_lammps_dump(std::string_view head);

} // namespace cg::io
