// GROMACS .xtc trajectories, decoded by cg (XDR).
#pragma once

#include "io/reader.hpp"

#include <memory>
#include <string_view>

namespace cg::io {

std::unique_ptr<Reader> open_xtc(const std::string& path, ReadOptions options);
bool sniff_xtc(std::string_view head);

} // namespace cg::io

namespace cg::io::xtc {

/// Decodes the compressed coordinates of one xtc frame (GROMACS libxdrf's xdr3dfcoord scheme):
/// `data` holds `nbytes` bytes of the bit stream; the result, 3 * natoms floats in nm, goes to
/// `out`. Returns false when the stream is inconsistent (it ends early, or a value is out of
/// range).
bool decode_coordinates(const unsigned char* data, std::size_t nbytes, std::size_t natoms,
                        float precision, const std::int32_t minint[3], const std::int32_t maxint[3],
                        std::int32_t smallidx, float* out);

} // namespace cg::io::xtc
