#include "harnesses.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string_view>

#include "command_line.h"
#include "quadtrack/cli.h"
#include "quadtrack/learning.h"
#include "quadtrack/montecarlo.h"
#include "quadtrack/scenario.h"
#include "quadtrack/shortest_double.h"
#include "quadtrack/simulation.h"
#include "quadtrack/tuning.h"
#include "quadtrack/validation.h"

namespace quadtrack::fuzz {

namespace {
/// A broken promise: say which and abort (libFuzzer records the input; the replay test fails).
[[noreturn]] void finding(const std::string& what) {
  std::fprintf(stderr, "fuzz finding: %s\n", what.c_str());
  std::abort();
}

std::vector<std::string> lines(std::string_view text) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t end = std::min(text.find('\n', start), text.size());
    out.emplace_back(text.substr(start, end - start));
    start = end + 1;
  }
  return out;
}

const std::string& presetByByte(std::uint8_t b) {
  static const std::vector<std::string> names = presetNames();
  return names[b % names.size()];
}

/// An accepted scenario writes a text that reads back to the same text, and is valid.
void checkRoundTrip(const Scenario& sc) {
  if (Issues issues = sc.validate(); !issues.empty())
    finding("an accepted scenario does not validate: " + issues.front().message());
  const std::string once = scenarioToJson(sc);
  Scenario again;
  try {
    again = scenarioFromJson(once, "round trip");
  } catch (const InputError& e) {
    finding("a written scenario is refused when read back: " + e.issues().front().message() + "\n" +
            once);
  }
  const std::string twice = scenarioToJson(again);
  if (twice != once) finding("the round trip changes the scenario:\n" + once + "\n---\n" + twice);
}
}  // namespace

int scenarioFile(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  Scenario sc;
  try {
    sc = scenarioFromJson(text, "fuzz.json");
  } catch (const InputError&) {
    return 0;
  }
  checkRoundTrip(sc);
  return 0;
}

int overrides(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  std::vector<std::string> sets, ats;
  for (std::string& l : lines(text)) {
    if (!l.empty() && l[0] == '@')
      ats.push_back(l.substr(1));
    else if (!l.empty())
      sets.push_back(std::move(l));
  }
  Scenario sc;
  try {
    sc = applyOverrides(*preset(presetByByte(data[0])), sets);
    addTimedChanges(ats, sc);
  } catch (const InputError&) {
    return 0;
  }
  checkRoundTrip(sc);
  // A few ticks of the accepted scenario (the sanitizers watch the arithmetic); a run may end
  // diverged, never otherwise.
  try {
    Simulation sim(sc);
    sim.advance(20);
    if (sim.status() == RunStatus::kDiverged && sim.reason().empty())
      finding("a run diverged without a reason");
  } catch (const InputError& e) {
    finding("an accepted scenario cannot be simulated: " + e.issues().front().message());
  }
  return 0;
}

int specs(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  const Scenario base = *preset(presetByByte(data[1]));
  const std::string text(reinterpret_cast<const char*>(data) + 2, size - 2);
  try {
    if (data[0] == 'L') {
      // A --learn spec: parsed and validated against the preset; what is accepted is bounded.
      const LearnSpec spec = learnSpecFromJson(text, "learn.json");
      if (spec.validate(base).empty()) {
        if (spec.hidden.empty() || spec.hidden.size() > 4 || spec.excitation_flights > 200 ||
            spec.max_epochs > 100000)
          finding("an unbounded learning spec was accepted");
      }
    } else if (data[0] == 'W') {
      // A learned model file: when accepted, written and read again to the same text, and
      // evaluated (with its Jacobian) at hover without tripping a sanitizer.
      const LearnedModel m = LearnedModel::fromJson(text, "model.json");
      const std::string again = m.toJson();
      if (LearnedModel::fromJson(again, "again.json").toJson() != again)
        finding("a learned model's file changed on its round trip");
      Eigen::Matrix<double, 3, 12> Jx;
      Eigen::Matrix<double, 3, 4> Ju;
      (void)m.residual(State::Zero(), Vec4::Ones(), &Jx, &Ju);
      (void)m.compatibility(base.vehicle, "nmpc.learned_model", "model.json");
    } else if (data[0] == 'M') {
      // A Monte Carlo spec: parsed, validated against the preset, its first run drawn.
      const MonteCarloSpec spec = monteCarloSpecFromJson(text, base, "mc.json");
      if (spec.runs < 1 || spec.runs > kHardMaxMonteCarloRuns ||
          (spec.runs > kMaxMonteCarloRuns && !spec.confirm_large))
        finding("a Monte Carlo study of " + std::to_string(spec.runs) + " runs was accepted");
      Scenario sc;
      try {
        (void)drawRun(base, spec, 0, sc);
      } catch (const InputError& e) {
        if (e.issues().empty()) finding("an invalid draw without a message");
      }
    } else if (data[0] % 2 == 0) {
      const TuneSpec spec = tuneSpecFromJson(text, "tune.json");
      (void)spec.validate(base);
    } else {
      const SweepSpec spec = sweepSpecFromJson(text, "sweep.json");
      const long runs = sweepRuns(spec);
      if (runs < 1 || runs > kHardMaxSweepRuns || (runs > kMaxSweepRuns && !spec.confirm_large))
        finding("a sweep of " + std::to_string(runs) + " runs was accepted");
      for (const SweepAxis& a : spec.axes)
        (void)checkNumericPath(base, a.path, "path");
    }
  } catch (const InputError&) {
  }
  return 0;
}

int commandLine(const std::uint8_t* data, std::size_t size) {
  const std::vector<std::string> args =
      lines(std::string_view(reinterpret_cast<const char*>(data), size));
  try {
    (void)app::parseCommandLine(args);
  } catch (const InputError& e) {
    if (e.issues().empty()) finding("a refusal without a message");
  }
  return 0;
}

int shortestDouble(const std::uint8_t* data, std::size_t size) {
  for (std::size_t at = 0; at + 8 <= size; at += 8) {
    double v;
    std::memcpy(&v, data + at, sizeof v);
    char want[64], got[kShortestDoubleMaxChars];
    const char* want_end = std::to_chars(want, want + sizeof want, v).ptr;
    const char* got_end = writeShortest(got, v);
    const std::string a(want, static_cast<std::size_t>(want_end - want));
    const std::string b(got, static_cast<std::size_t>(got_end - got));
    if (a != b) finding("writeShortest wrote '" + b + "' where to_chars writes '" + a + "'");
    // Its exact path alone and its portable layout: the same bytes.
    char other[kShortestDoubleMaxChars];
    for (auto* write : {detail::writeShortestExact, detail::writeShortestPortable}) {
      const char* other_end = write(other, v);
      if (std::string(other, static_cast<std::size_t>(other_end - other)) != a)
        finding("a path of writeShortest wrote '" +
                std::string(other, static_cast<std::size_t>(other_end - other)) +
                "' where to_chars writes '" + a + "'");
    }
    // A batch of the input's values (prepareShortest, writePrepared), with the CPU's lanes.
    if (at == 0) {
      const int n = static_cast<int>(std::min<std::size_t>(size / 8, ShortestBatch::kCapacity));
      double values[ShortestBatch::kCapacity];
      std::memcpy(values, data, static_cast<std::size_t>(n) * 8);
      ShortestBatch batch;
      // Twice on the same batch, as a CSV writer reuses it row after row: the second time with
      // the values' neighbours of the same exponent mostly (the exponents' words kept) and the
      // input's other end (where they change).
      for (int pass = 0; pass < 2; ++pass) {
        if (pass == 1)
          for (int i = 0; i < n; ++i)
            values[i] = (i % 3 == 2) ? values[n - 1 - i] : std::nextafter(values[i], 0.0);
        prepareShortest(values, n, batch);
        for (int i = 0; i < n; ++i) {
          char w[64], g[kShortestDoubleMaxChars];
          const std::string expect(w, std::to_chars(w, w + sizeof w, values[i]).ptr);
          const std::string written(g, writePrepared(g, values[i], batch, i));
          if (written != expect)
            finding("a batch wrote '" + written + "' where to_chars writes '" + expect + "'" +
                    (pass == 1 ? " (the batch reused)" : ""));
        }
      }
    }
    if (std::isnan(v)) continue;
    double back = 0;
    const auto r = std::from_chars(got, got_end, back);
    if (r.ec != std::errc() || r.ptr != got_end || std::memcmp(&back, &v, sizeof v) != 0)
      finding("'" + b + "' does not read back to the double it was written from");
  }
  return 0;
}

const std::vector<Target>& targets() {
  static const std::vector<Target> all = {{"scenario", scenarioFile},
                                          {"overrides", overrides},
                                          {"specs", specs},
                                          {"command_line", commandLine},
                                          {"shortest_double", shortestDouble}};
  return all;
}

}  // namespace quadtrack::fuzz
