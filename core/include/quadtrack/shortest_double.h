#pragma once
/// \file shortest_double.h
/// The shortest decimal form of a double that reads back to the same double, for the CSV's cells:
/// the digits come from the Schubfach algorithm (R. Giulietti, "The Schubfach way to render
/// doubles", 2021) and the layout follows std::to_chars(first, last, v), so the bytes are that
/// call's for every double (tests/test_shortest_double.cpp compares them on every power of two,
/// the subnormals' edges and millions of seeded random values; fuzz target shortest_double). On
/// a run's values it takes 44-57 ns a cell against 83-91 ns for libstdc++'s to_chars
/// (quadtrack_micro_bench, same runs, 20 December 2026: 1.5-1.9x on a slow, drifting host).

namespace quadtrack {

/// Writes the characters of std::to_chars(first, first + kShortestDoubleMaxChars, v) at first
/// (no terminating NUL) and returns the end: the shortest round-trip digits, fixed notation when
/// it is not longer than the scientific one ("0.001", "1e-05", "123.5", "1.5e+300"), "-0" for
/// negative zero and "inf", "-inf", "nan" or "-nan" as to_chars writes them.
char* writeShortest(char* first, double v);

/// No result is longer than this (e.g. "-2.2250738585072014e-308" has 24 characters).
inline constexpr int kShortestDoubleMaxChars = 24;

}  // namespace quadtrack
