#pragma once
/// \file lanes.h (private to the core)
/// Doubles in vector registers for the staged Dormand-Prince kernels (dynamics.cpp, plant.cpp):
/// GCC's vector extension, whose +, - and * act lane by lane and broadcast a double operand, so
/// the dopri:: formulas read the same for them and give each lane the bits of the scalar
/// formula. The baseline kernel holds four lanes in two SSE2 registers, the AVX2 kernel in one.

// GCC and clang note that passing a Lanes4 by value to a baseline function would have another
// ABI with AVX; every such function is inlined into the kernels, so no call passes one.
#if defined(__clang__)
#pragma clang diagnostic ignored "-Wunknown-warning-option"
#endif
#pragma GCC diagnostic ignored "-Wpsabi"

#include <cstring>

namespace quadtrack::lanes {

typedef double Lanes2 __attribute__((vector_size(16)));
typedef double Lanes4 __attribute__((vector_size(32)));

/// The lanes of an Eigen vector from component i.
template <class L, class V>
[[gnu::always_inline]] inline L load(const V& v, int i) {
  L r;
  std::memcpy(&r, v.data() + i, sizeof r);
  return r;
}
template <class L, class V>
[[gnu::always_inline]] inline void store(V& v, int i, L x) {
  std::memcpy(v.data() + i, &x, sizeof x);
}

}  // namespace quadtrack::lanes

/// Whether the kernels have an AVX2 version (chosen at run time, KernelIsa in dynamics.h).
#if (defined(__x86_64__) || defined(__i386__)) && defined(__GNUC__)
#define QUADTRACK_KERNEL_AVX2 1
#else
#define QUADTRACK_KERNEL_AVX2 0
#endif
