#pragma once
/// \file shortest_double.h
/// The shortest decimal form of a double that reads back to the same double, for the CSV's cells,
/// in std::to_chars(first, last, v)'s layout, so the bytes are that call's for every double
/// (tests/test_shortest_double.cpp compares them on every power of two, the subnormals' edges,
/// short binary fractions and millions of seeded random values; fuzz target shortest_double).
/// Two paths give the digits: a fast one (one 64 x 128-bit product, shortest_double.cpp says
/// why it is exact where it decides) for almost every cell, and the Schubfach algorithm
/// (R. Giulietti, "The Schubfach way to render doubles", 2021) for the rest: zero, subnormals,
/// powers of two, integers, and the values the fast path declines near a tie or an interval's
/// end. On a run's values a cell takes ~15 ns against ~33 ns for libstdc++'s to_chars
/// (quadtrack_micro_bench, 24 December 2026).

#include <cstdint>

namespace quadtrack {

/// Writes the characters of std::to_chars(first, first + kShortestDoubleMaxChars, v) at first
/// (no terminating NUL) and returns the end: the shortest round-trip digits, fixed notation when
/// it is not longer than the scientific one ("0.001", "1e-05", "123.5", "1.5e+300"), "-0" for
/// negative zero and "inf", "-inf", "nan" or "-nan" as to_chars writes them.
char* writeShortest(char* first, double v);

/// The decimals of up to kCapacity values, found together (prepareShortest) and written one by
/// one (writePrepared): the bytes are writeShortest's. A CSV row's cells are prepared at once:
/// with AVX-512 (chosen at run time) 8 values a step, in the lanes of the fast path's same
/// integer arithmetic; a cell took 9.7 instead of 14.2 ns on the 40 s circle's values.
///
/// A batch reused from row to row also keeps, per group of 8 lanes, what depends on the values'
/// binary exponents alone (the power of ten's table words, the scale, the interval's half
/// width): a run's columns keep their exponent for many rows, so the lanes look up the table
/// only where a group's exponents changed (in 90 % of the 40 s circle's groups at
/// log_interval = 0.001 none did). The cache is checked on every exponent (it cannot be stale),
/// so any sequence of values gives writeShortest's bytes. A row took 286 instead of 301 ns in
/// quadtrack_micro_bench (CsvRowWriterInOrder, 0.01 s rows), 264 instead of 304 ns in the
/// 0.001 s stream (quadtrack_bench), on the 2-core VM of 25 December 2026.
struct ShortestBatch {
  static constexpr int kCapacity = 48;
  alignas(64) std::uint64_t m17[kCapacity];  // the fast path's 17 digits of value i
  alignas(64) std::int64_t e17[kCapacity];   // the exponent of m17's last digit
  std::uint64_t decided = 0;                 // bit i: the fast path decided value i
  std::uint64_t groups_reused = 0;           // groups of 8 lanes that reused their exponents' words
  // The exponents' words per lane (used by the AVX-512 lanes): tag = biased exponent + 1, 0 for
  // none yet.
  alignas(64) std::int64_t tag[kCapacity] = {};
  alignas(64) std::int64_t k[kCapacity] = {};
  alignas(64) std::int64_t sigma[kCapacity] = {};
  alignas(64) std::uint64_t g_hi[kCapacity] = {};
  alignas(64) std::uint64_t g_lo[kCapacity] = {};
  alignas(64) std::uint64_t h[kCapacity] = {};
  std::uint8_t exponent_declines[kCapacity / 8] = {};  // per group: lanes declined by exponent
};
/// Prepares v[0..n) for writePrepared; std::invalid_argument unless 0 <= n <= kCapacity.
void prepareShortest(const double* v, int n, ShortestBatch& batch);
/// writeShortest(first, v) for the batch's value i, v (prepared by prepareShortest).
char* writePrepared(char* first, double v, const ShortestBatch& batch, int i);

namespace detail {
/// Whether prepareShortest uses its AVX-512 lanes (the CPU has AVX-512F and DQ); the setter
/// chooses for tests and benchmarks and returns false, changing nothing, when it cannot.
bool shortestBatchVectorised();
bool setShortestBatchVectorised(bool on);
/// Schubfach alone (no fast path): for tests that compare the two paths.
char* writeShortestExact(char* first, double v);
/// Both paths with the portable (64-bit word) digit layout that non-SSE2 targets use: for tests
/// that check it on this one.
char* writeShortestPortable(char* first, double v);
/// The 16 digits of x < 10^16 (leading zeros included) at p, by the layout in use or the
/// portable one: for a test of every 8-digit half.
void writeSixteenDigits(char* p, unsigned long long x, bool portable);
}  // namespace detail

/// No result is longer than this (e.g. "-2.2250738585072014e-308" has 24 characters).
inline constexpr int kShortestDoubleMaxChars = 24;

}  // namespace quadtrack
