#pragma once
/// \file harnesses.h
/// The fuzz targets, one function per input path. Each takes arbitrary bytes and must end in one
/// of two ways: the input is refused with an InputError (a clear message), or it is accepted and
/// what was accepted is consistent (round trips are stable, a built scenario steps without
/// tripping a sanitizer). Anything else is a finding: a crash, a sanitizer report, another
/// exception type escaping, or a failed check (which aborts with its reason).
///
/// The same functions serve libFuzzer (fuzz_main.cpp, built with QUADTRACK_FUZZ=ON and clang's
/// -fsanitize=fuzzer,address,undefined) and the replay test of the ordinary suite
/// (tests/test_fuzz_replay.cpp), which feeds them the seed corpus and every input a fuzzer
/// has found (fuzz/regressions/<target>/).

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace quadtrack::fuzz {

/// A scenario file: parse; when accepted, write and parse again: the two texts must be equal.
int scenarioFile(const std::uint8_t* data, std::size_t size);
/// --set and --at: the first byte picks a preset, the rest are lines "KEY=VALUE" (a --set) or
/// "@T:KEY=VALUE" (an --at). When accepted: the round trip as above, and 20 controller ticks.
int overrides(const std::uint8_t* data, std::size_t size);
/// Tuning and sweep specs (the first byte picks which) against a preset.
int specs(const std::uint8_t* data, std::size_t size);
/// The command line: arguments separated by newlines, parsed (never run).
int commandLine(const std::uint8_t* data, std::size_t size);
/// The CSV's number writer: the bytes, eight at a time, as doubles; writeShortest must write
/// exactly std::to_chars's characters, and they must read back (from_chars) to the same bits.
int shortestDouble(const std::uint8_t* data, std::size_t size);

struct Target {
  const char* name;
  int (*run)(const std::uint8_t*, std::size_t);
};
/// Every target, by the name of its executable (fuzz_<name>) and corpus folder.
const std::vector<Target>& targets();

}  // namespace quadtrack::fuzz
