#include "core/simd.hpp"

#include <cstdlib>
#include <cstring>

namespace cg {

bool use_avx2() {
    static const bool yes = [] {
        const char* want = std::getenv("CG_SIMD");
        if (want && std::strcmp(want, "baseline") == 0) return false;
#if defined(__x86_64__) && defined(__GNUC__)
        return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
        return false;
#endif
    }();
    return yes;
}

} // namespace cg
