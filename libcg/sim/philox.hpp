// The pair noise's random numbers: Philox4x32-10, the counter-based generator of Salmon et al.
// (SC'11) as Random123 defines it, for a whole row of pairs at once in SIMD lanes (Random123's
// own version works through its array structs, one counter at a time, and a loop of its calls
// does not vectorise). The tests check every word against r123::Philox4x32.
#pragma once

#include <cstddef>
#include <cstdint>

namespace cg::sim {

/// For k < n: Philox4x32-10 of the counter (ctr0, min(idi, ids[k]), max(idi, ids[k]), ctr3)
/// under the key (key0, key1); its four words go to out[m * stride + k], m = 0 .. 3. Works in
/// groups of four pairs: ids and out must have room for n rounded up to a multiple of 4.
void philox_pairs(std::uint32_t idi, const std::uint32_t* ids, std::size_t n, std::uint32_t ctr0,
                  std::uint32_t ctr3, std::uint32_t key0, std::uint32_t key1, std::uint32_t* out,
                  std::size_t stride);

} // namespace cg::sim
