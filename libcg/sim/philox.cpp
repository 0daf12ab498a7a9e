#include "sim/philox.hpp"

#include "core/simd.hpp"

#include <cstring>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define CG_PHILOX_X86 1
#endif

// The vector types below pass between functions that are all inlined into the two entry
// points, so GCC's note that 32-byte vectors change the ABI without AVX does not apply.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace cg::sim {

namespace {

// Four 32-bit words, each in the low half of a 64-bit lane: the 32 x 32 -> 64 bit products are
// then single (v)pmuludq instructions, and the high halves, which no step reads before the
// final truncation, need no clearing.
typedef std::uint64_t u64x4 __attribute__((vector_size(32)));
typedef std::uint32_t u32x4 __attribute__((vector_size(16)));

// The low 32 bits of each lane of a times those of b, as 64-bit products.
#ifdef CG_PHILOX_X86
__attribute__((target("avx2"), always_inline)) inline u64x4 mul32_avx2(u64x4 a, u64x4 b) {
    return reinterpret_cast<u64x4>(
        _mm256_mul_epu32(reinterpret_cast<__m256i>(a), reinterpret_cast<__m256i>(b)));
}
#endif
[[gnu::always_inline]] inline u64x4 mul32_base(u64x4 a, u64x4 b) {
#ifdef CG_PHILOX_X86
    __m128i a2[2], b2[2];
    std::memcpy(a2, &a, sizeof a);
    std::memcpy(b2, &b, sizeof b);
    const __m128i p[2] = {_mm_mul_epu32(a2[0], b2[0]), _mm_mul_epu32(a2[1], b2[1])};
    u64x4 r;
    std::memcpy(&r, p, sizeof r);
    return r;
#else
    return (a & 0xFFFFFFFFu) * b;
#endif
}

template <typename Mul>
[[gnu::always_inline]] inline void
philox_lanes(std::uint32_t idi, const std::uint32_t* ids, std::size_t n, std::uint32_t ctr0,
             std::uint32_t ctr3, std::uint32_t key0, std::uint32_t key1, std::uint32_t* out,
             std::size_t stride, Mul mul) {
    const u64x4 m0 = u64x4{} + 0xD2511F53u, m1 = u64x4{} + 0xCD9E8D57u;
    const u32x4 vi = u32x4{} + idi;
    for (std::size_t k = 0; k < n; k += 4) {
        u32x4 vj;
        std::memcpy(&vj, ids + k, sizeof vj);
        const u32x4 lo = vj < vi ? vj : vi, hi = vj < vi ? vi : vj;
        u64x4 c0 = u64x4{} + ctr0, c1 = __builtin_convertvector(lo, u64x4);
        u64x4 c2 = __builtin_convertvector(hi, u64x4), c3 = u64x4{} + ctr3;
        std::uint32_t k0 = key0, k1 = key1;
        for (int round = 0; round < 10; ++round) {
            const u64x4 p0 = mul(c0, m0), p1 = mul(c2, m1);
            c0 = (p1 >> 32) ^ c1 ^ k0;
            c2 = (p0 >> 32) ^ c3 ^ k1;
            c1 = p1;
            c3 = p0;
            k0 += 0x9E3779B9u; // the Weyl key schedule
            k1 += 0xBB67AE85u;
        }
        const u32x4 w[4] = {__builtin_convertvector(c0, u32x4), __builtin_convertvector(c1, u32x4),
                            __builtin_convertvector(c2, u32x4), __builtin_convertvector(c3, u32x4)};
        for (std::size_t m = 0; m < 4; ++m)
            std::memcpy(out + m * stride + k, &w[m], sizeof w[m]);
    }
}

#ifdef CG_PHILOX_X86
__attribute__((target("avx2"))) void philox_avx2(std::uint32_t idi, const std::uint32_t* ids,
                                                 std::size_t n, std::uint32_t ctr0,
                                                 std::uint32_t ctr3, std::uint32_t key0,
                                                 std::uint32_t key1, std::uint32_t* out,
                                                 std::size_t stride) {
    philox_lanes(idi, ids, n, ctr0, ctr3, key0, key1, out, stride, mul32_avx2);
}
#endif

void philox_base(std::uint32_t idi, const std::uint32_t* ids, std::size_t n, std::uint32_t ctr0,
                 std::uint32_t ctr3, std::uint32_t key0, std::uint32_t key1, std::uint32_t* out,
                 std::size_t stride) {
    philox_lanes(idi, ids, n, ctr0, ctr3, key0, key1, out, stride, mul32_base);
}

} // namespace

void philox_pairs(std::uint32_t idi, const std::uint32_t* ids, std::size_t n, std::uint32_t ctr0,
                  std::uint32_t ctr3, std::uint32_t key0, std::uint32_t key1, std::uint32_t* out,
                  std::size_t stride) {
#ifdef CG_PHILOX_X86
    if (use_avx2()) return philox_avx2(idi, ids, n, ctr0, ctr3, key0, key1, out, stride);
#endif
    philox_base(idi, ids, n, ctr0, ctr3, key0, key1, out, stride);
}

} // namespace cg::sim
