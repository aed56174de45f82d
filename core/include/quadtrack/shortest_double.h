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

namespace quadtrack {

/// Writes the characters of std::to_chars(first, first + kShortestDoubleMaxChars, v) at first
/// (no terminating NUL) and returns the end: the shortest round-trip digits, fixed notation when
/// it is not longer than the scientific one ("0.001", "1e-05", "123.5", "1.5e+300"), "-0" for
/// negative zero and "inf", "-inf", "nan" or "-nan" as to_chars writes them.
char* writeShortest(char* first, double v);

namespace detail {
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
