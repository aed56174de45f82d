#include "quadtrack/montecarlo.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "json_reader.h"
#include "quadtrack/environment.h"
#include "quadtrack/metrics.h"
#include "quadtrack/parameters.h"
#include "quadtrack/simulation.h"
#include "quadtrack/tuning.h"
#include "quadtrack/work_pool.h"

namespace quadtrack {

using detail::json;
using detail::Reader;

namespace {
const std::vector<std::pair<std::string, Distribution>> kDistributions = {
    {"uniform", Distribution::kUniform},
    {"normal", Distribution::kNormal},
    {"relative", Distribution::kRelative}};
const char* kAxes[6] = {"x", "y", "z", "phi", "theta", "psi"};
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The seeds a run gets: in the registry's range [0, 2^31 - 1].
long seedFrom(Rng& rng) {
  return static_cast<long>(rng.next() >> 33);
}

/// Collects the streamed metrics of one run, and every `stride`-th metric sample's pose.
class MetricsOnly final : public SampleSink {
 public:
  MetricsOnly(const Scenario& s, long stride, std::vector<float>* trace)
      : metrics(s), stride_(stride), trace_(trace) {}
  void logged(const Sample&) override {}
  void metric(const Sample& s) override {
    metrics.add(s);
    if (trace_ && n_++ % stride_ == 0)
      for (int i : {ix::x, ix::y, ix::z, ix::phi, ix::theta, ix::psi})
        trace_->push_back(static_cast<float>(s.s[i]));
  }
  MetricsAccumulator metrics;

 private:
  long stride_, n_ = 0;
  std::vector<float>* trace_;
};

std::string number(double v) {
  if (std::isnan(v)) return {};
  char buf[32];
  return std::string(buf, std::to_chars(buf, buf + sizeof buf, v).ptr);
}
}  // namespace

Issues MonteCarloSpec::validate(const Scenario& base) const {
  Issues issues;
  if (runs < 1 || runs > kHardMaxMonteCarloRuns)
    issues.push_back({"runs", std::to_string(runs),
                      "must be an integer in [1, " + std::to_string(kHardMaxMonteCarloRuns) + "]"});
  else if (runs > kMaxMonteCarloRuns && !confirm_large)
    issues.push_back({"runs", std::to_string(runs),
                      "is more than " + std::to_string(kMaxMonteCarloRuns) +
                          " runs; set \"confirm_large\": true to run it anyway"});
  if (threads < 0 || threads > 256)
    issues.push_back(
        {"threads", std::to_string(threads), "must be an integer in [0, 256] (0 = all cores)"});
  for (std::size_t i = 0; i < parameters.size(); ++i) {
    const MonteCarloParam& p = parameters[i];
    const std::string f = "parameters[" + std::to_string(i) + "]";
    Issues path = checkNumericPath(base, p.path, f + ".path");
    issues.insert(issues.end(), path.begin(), path.end());
    for (std::size_t j = 0; j < i; ++j)
      if (parameters[j].path == p.path)
        issues.push_back(
            {f + ".path", p.path,
             "is already parameters[" + std::to_string(j) + "]: vary each field once"});
    switch (p.distribution) {
      case Distribution::kUniform:
        if (!(std::isfinite(p.low) && std::isfinite(p.high) && p.low < p.high))
          issues.push_back({f + ".low", formatNumber(p.low),
                            "must be finite and below high = " + formatNumber(p.high)});
        break;
      case Distribution::kNormal:
        if (!std::isfinite(p.mean))
          issues.push_back({f + ".mean", formatNumber(p.mean), "must be a finite number"});
        if (!(std::isfinite(p.std) && p.std >= 0))
          issues.push_back({f + ".std", formatNumber(p.std), "must be a finite number >= 0"});
        break;
      case Distribution::kRelative:
        if (!(p.percent > 0 && p.percent <= 100))
          issues.push_back({f + ".percent", formatNumber(p.percent), "must be in (0, 100]"});
        break;
    }
  }
  return issues;
}

MonteCarloSpec monteCarloSpecFromJson(const std::string& text, const Scenario& base,
                                      const std::string& source) {
  const json j = detail::parseJsonText(text, source);
  MonteCarloSpec spec;
  Issues issues;
  {
    Reader top(&j, "", issues);
    int runs = static_cast<int>(spec.runs), seed = static_cast<int>(spec.seed);
    if (top.get("runs", true)) top.integer("runs", runs);
    top.integer("seed", seed);
    if (seed < 0) issues.push_back({"seed", std::to_string(seed), "must be an integer >= 0"});
    spec.runs = runs;
    spec.seed = static_cast<std::uint64_t>(std::max(seed, 0));
    top.boolean("reseed", spec.reseed);
    top.boolean("confirm_large", spec.confirm_large);
    top.integer("threads", spec.threads);
    if (const json* ps = top.get("parameters", true)) {
      if (!ps->is_array() || ps->empty()) {
        issues.push_back(
            {"parameters", detail::describe(*ps), "must be a non-empty array of parameters"});
      } else {
        for (std::size_t i = 0; i < ps->size(); ++i) {
          MonteCarloParam p;
          Reader r(&(*ps)[i], "parameters[" + std::to_string(i) + "]", issues);
          r.string("path", p.path, true);
          if (r.get("distribution", true)) r.choice("distribution", p.distribution, kDistributions);
          // Only the fields of the chosen distribution are read (another's are unknown fields).
          if (p.distribution == Distribution::kUniform) {
            r.number("low", p.low, false, true);
            r.number("high", p.high, false, true);
          } else if (p.distribution == Distribution::kNormal) {
            r.number("mean", p.mean, false, true);
            r.number("std", p.std, false, true);
          } else {
            r.number("percent", p.percent, false, true);
          }
          spec.parameters.push_back(p);
        }
      }
    }
  }
  if (issues.empty()) {
    issues = spec.validate(base);
  } else {
    // Every problem at once: the paths too, though the rest could not be read.
    for (std::size_t i = 0; i < spec.parameters.size(); ++i)
      if (!spec.parameters[i].path.empty()) {
        Issues p = checkNumericPath(base, spec.parameters[i].path,
                                    "parameters[" + std::to_string(i) + "].path");
        issues.insert(issues.end(), p.begin(), p.end());
      }
  }
  if (!issues.empty()) throw InputError(std::move(issues));
  return spec;
}

const std::vector<std::string>& monteCarloMetricNames() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n = {"t_end", "rmse_pos", "rmse_pos_last_half", "time_to_track_s",
                                  "control_effort"};
    for (const char* a : kAxes)
      n.push_back(std::string("rmse_") + a);
    for (const char* a : kAxes)
      n.push_back(std::string("max_abs_error_") + a);
    return n;
  }();
  return names;
}

namespace {
/// Run i's values and seeds from its own stream (no scenario is built).
MonteCarloRun drawValues(const Scenario& base, const MonteCarloSpec& spec, long index) {
  MonteCarloRun run;
  run.index = index;
  // Run i's own stream: its values never depend on another run (shards, threads).
  Rng rng(spec.seed, static_cast<std::uint64_t>(index));
  for (const MonteCarloParam& p : spec.parameters) {
    double v = 0;
    switch (p.distribution) {
      case Distribution::kUniform:
        v = p.low + (p.high - p.low) * rng.uniform();
        break;
      case Distribution::kNormal:
        v = p.mean + p.std * rng.normal();
        break;
      case Distribution::kRelative:
        v = paramNumber(base, resolveParam(p.path, "parameter")) *
            (1 + p.percent / 100 * (2 * rng.uniform() - 1));
        break;
    }
    run.values.push_back(isIntegerParam(p.path) ? std::round(v) : v);
  }
  if (spec.reseed) {
    run.noise_seed = seedFrom(rng);
    run.turbulence_seed = seedFrom(rng);
  }
  return run;
}

/// The scenario run `run` flies; throws InputError when its values are not valid.
Scenario applyRun(const Scenario& base, const MonteCarloSpec& spec, const MonteCarloRun& run) {
  std::vector<std::pair<ParamRef, double>> set;
  for (std::size_t i = 0; i < spec.parameters.size(); ++i)
    set.emplace_back(resolveParam(spec.parameters[i].path, "parameter"), run.values[i]);
  if (run.noise_seed >= 0) {
    set.emplace_back(resolveParam("sensors.seed"), static_cast<double>(run.noise_seed));
    set.emplace_back(resolveParam("environment.turbulence.seed"),
                     static_cast<double>(run.turbulence_seed));
  }
  return withNumbers(base, set);
}

void runOne(const Scenario& base, const MonteCarloSpec& spec, long index, MonteCarloRun& run,
            const std::atomic<bool>* cancel) {
  run = drawValues(base, spec, index);
  run.metrics.assign(monteCarloMetricNames().size(), kNaN);
  Scenario sc;
  try {
    sc = applyRun(base, spec, run);
  } catch (const InputError& e) {
    run.status = "invalid";  // e.g. a normal draw of a negative mass
    run.reason = e.issues().empty() ? "invalid scenario" : e.issues().front().message();
    return;
  }
  // The trace: every stride-th metric sample (sse_interval apart), about trace_points of them.
  long stride = 1;
  if (spec.trace_points > 0) {
    const double samples = sc.duration_s / sc.sse_interval_s;
    stride = std::max(1L, static_cast<long>(std::ceil(samples / spec.trace_points)));
    run.trace_dt = stride * sc.sse_interval_s;
    run.trace.reserve(static_cast<std::size_t>(6 * (samples / stride + 2)));
  }
  MetricsOnly sink(sc, stride, spec.trace_points > 0 ? &run.trace : nullptr);
  Simulation sim(sc, &sink);
  while (sim.status() == RunStatus::kRunning) {
    sim.advance(2000);
    if (cancel && cancel->load(std::memory_order_relaxed)) {
      run.status = "cancelled";
      return;
    }
  }
  const Summary s = summarize(sim, sink.metrics, 0);
  run.status = toString(s.status);
  if (s.status != RunStatus::kFinished) run.reason = s.reason;
  run.metrics[0] = s.t_end;
  if (s.status != RunStatus::kFinished) return;  // a partial run's errors are not comparable
  auto opt = [](const std::optional<double>& v) { return v ? *v : kNaN; };
  run.metrics[1] = opt(s.rmse_pos);
  run.metrics[2] = opt(s.rmse_pos_last_half);
  run.metrics[3] = opt(s.time_to_track_s);
  run.metrics[4] = s.control_effort;
  for (const AxisMetrics& a : s.axes)
    for (int k = 0; k < 6; ++k)
      if (a.axis == kAxes[k]) {
        run.metrics[5 + k] = a.rmse;
        run.metrics[11 + k] = a.max_abs_error;
      }
}
}  // namespace

MonteCarloRun drawRun(const Scenario& base, const MonteCarloSpec& spec, long index, Scenario& out) {
  MonteCarloRun run = drawValues(base, spec, index);
  out = applyRun(base, spec, run);
  return run;
}

void monteCarloStream(const Scenario& base, const MonteCarloSpec& spec, int shard_k, int shard_n,
                      const std::function<void(const MonteCarloRun&)>& row,
                      const std::function<void(long, long)>& progress,
                      const std::atomic<bool>* cancel) {
  if (!(shard_n >= 1 && shard_k >= 1 && shard_k <= shard_n))
    throw std::invalid_argument("monteCarloStream: shard k/n needs 1 <= k <= n");
  // The runs of this shard: i = k - 1, k - 1 + n, ...
  const long first = shard_k - 1;
  const long total = spec.runs > first ? (spec.runs - first + shard_n - 1) / shard_n : 0;
  const int threads = spec.threads > 0
                          ? spec.threads
                          : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::mutex mutex;  // guards the reorder buffer and the callbacks
  std::map<long, MonteCarloRun> ahead;
  long next = 0, done = 0;
  WorkPool::shared().run(
      static_cast<int>(total),
      [&](int j, int) {
        MonteCarloRun run;
        runOne(base, spec, first + static_cast<long>(j) * shard_n, run, cancel);
        const std::lock_guard<std::mutex> lock(mutex);
        ahead.emplace(j, std::move(run));
        for (auto it = ahead.begin(); it != ahead.end() && it->first == next;
             it = ahead.erase(it)) {
          if (row) row(it->second);
          ++next;
        }
        ++done;
        if (progress) progress(done, total);
      },
      threads);
}

std::string monteCarloCsvHeader(const MonteCarloSpec& spec) {
  std::string h = "run";
  for (const MonteCarloParam& p : spec.parameters)
    h += "," + p.path;
  h += ",noise_seed,turbulence_seed,status,reason";
  for (const std::string& m : monteCarloMetricNames())
    h += "," + m;
  return h + "\n";
}

void appendMonteCarloRow(std::string& out, const MonteCarloRun& r) {
  // Appended piece by piece: no "," + temporary string per field.
  out += std::to_string(r.index);
  for (double v : r.values) {
    out += ',';
    out += number(v);
  }
  out += ',';
  if (r.noise_seed >= 0) out += std::to_string(r.noise_seed);
  out += ',';
  if (r.turbulence_seed >= 0) out += std::to_string(r.turbulence_seed);
  std::string reason = r.reason;
  std::replace(reason.begin(), reason.end(), ',', ';');
  std::replace(reason.begin(), reason.end(), '\n', ' ');
  out += ',';
  out += r.status;
  out += ',';
  out += reason;
  for (double m : r.metrics) {
    out += ',';
    out += number(m);
  }
  out += '\n';
}

MonteCarloEnvelope monteCarloEnvelope(const std::vector<MonteCarloRun>& runs, double lo_q,
                                      double hi_q) {
  MonteCarloEnvelope e;
  std::size_t n = 0;
  double dt = 0;
  for (const MonteCarloRun& r : runs)
    if (r.status == "finished" && !r.trace.empty()) {
      n = std::max(n, r.trace.size() / 6);
      dt = r.trace_dt;
      ++e.runs;
    }
  if (e.runs == 0) return e;
  std::vector<double> col;
  col.reserve(static_cast<std::size_t>(e.runs));
  auto q = [&](double p) {
    // Linear interpolation between order statistics, as for the summary.
    const double h = (static_cast<double>(col.size()) - 1) * p;
    const std::size_t lo = static_cast<std::size_t>(std::floor(h));
    const std::size_t hi = std::min(col.size() - 1, lo + 1);
    return col[lo] + (h - static_cast<double>(lo)) * (col[hi] - col[lo]);
  };
  for (std::size_t j = 0; j < n; ++j) {
    e.t.push_back(static_cast<double>(j) * dt);
    for (int k = 0; k < 6; ++k) {
      col.clear();
      for (const MonteCarloRun& r : runs)
        if (r.status == "finished" && 6 * j + k < r.trace.size()) col.push_back(r.trace[6 * j + k]);
      std::sort(col.begin(), col.end());
      e.lo[k].push_back(col.empty() ? kNaN : q(lo_q));
      e.hi[k].push_back(col.empty() ? kNaN : q(hi_q));
    }
  }
  return e;
}

std::pair<double, double> wilson95(long k, long n) {
  if (n <= 0) return {0, 1};
  const double z = 1.959963984540054, z2 = z * z;
  const double p = static_cast<double>(k) / n, nn = static_cast<double>(n);
  const double centre = (p + z2 / (2 * nn)) / (1 + z2 / nn);
  const double half = z / (1 + z2 / nn) * std::sqrt(p * (1 - p) / nn + z2 / (4 * nn * nn));
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

namespace {
ColumnStats stats(std::vector<double> v) {
  ColumnStats s;
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return std::isnan(x); }), v.end());
  s.n = static_cast<long>(v.size());
  if (v.empty()) {
    s.mean = s.p5 = s.p50 = s.p95 = s.min = s.max = kNaN;
    return s;
  }
  std::sort(v.begin(), v.end());
  double sum = 0;
  for (double x : v)
    sum += x;
  s.mean = sum / static_cast<double>(v.size());
  // Linear interpolation between the order statistics at h = (n - 1) q (numpy's default).
  auto q = [&](double p) {
    const double h = (static_cast<double>(v.size()) - 1) * p;
    const std::size_t lo = static_cast<std::size_t>(std::floor(h));
    const std::size_t hi = std::min(v.size() - 1, lo + 1);
    return v[lo] + (h - static_cast<double>(lo)) * (v[hi] - v[lo]);
  };
  s.p5 = q(0.05);
  s.p50 = q(0.5);
  s.p95 = q(0.95);
  s.min = v.front();
  s.max = v.back();
  return s;
}
}  // namespace

MonteCarloSummary summarizeMonteCarlo(const MonteCarloSpec& spec,
                                      const std::vector<MonteCarloRun>& runs) {
  MonteCarloSummary s;
  s.runs = static_cast<long>(runs.size());
  for (const MonteCarloRun& r : runs) {
    s.finished += r.status == "finished";
    s.diverged += r.status == "diverged";
    s.invalid += r.status == "invalid";
    s.cancelled += r.status == "cancelled";
  }
  const long judged = s.runs - s.cancelled;
  s.divergence_rate = judged > 0 ? static_cast<double>(s.diverged) / judged : 0;
  s.wilson95 = wilson95(s.diverged, judged);
  for (std::size_t p = 0; p < spec.parameters.size(); ++p) {
    std::vector<double> col;
    for (const MonteCarloRun& r : runs)
      if (r.status != "cancelled" && p < r.values.size()) col.push_back(r.values[p]);
    s.parameters.emplace_back(spec.parameters[p].path, stats(std::move(col)));
  }
  const auto& names = monteCarloMetricNames();
  for (std::size_t m = 0; m < names.size(); ++m) {
    std::vector<double> col;
    for (const MonteCarloRun& r : runs)
      if (r.status == "finished" && m < r.metrics.size()) col.push_back(r.metrics[m]);
    const ColumnStats c = stats(std::move(col));
    if (c.n > 0) s.metrics.emplace_back(names[m], c);
  }
  return s;
}

std::string mergeMonteCarloCsv(const std::vector<std::pair<std::string, std::string>>& shards,
                               MonteCarloSummary& summary, bool* sweep) {
  if (shards.empty()) throw InputError({{"--merge", "", "needs at least one shard CSV"}});
  std::string header;
  std::map<long, std::string> rows;  // run -> its line, as written
  std::map<long, std::string> where;
  for (const auto& [name, text] : shards) {
    std::size_t pos = 0;
    long line_no = 0;
    while (pos < text.size()) {
      const std::size_t end = std::min(text.find('\n', pos), text.size());
      const std::string line = text.substr(pos, end - pos);
      pos = end + 1;
      ++line_no;
      if (line_no == 1) {
        const bool mc = line.find(",status,reason,") != std::string::npos;
        const std::string sweep_end = ",cost,status,reason";
        const bool sw =
            line.size() > sweep_end.size() &&
            line.compare(line.size() - sweep_end.size(), sweep_end.size(), sweep_end) == 0;
        if (line.rfind("run,", 0) != 0 || !(mc || sw))
          throw InputError({{name + ":1", line.substr(0, 60),
                             "is not the header of a --montecarlo or sharded --sweep CSV "
                             "(run,...,status,reason...)"}});
        if (header.empty())
          header = line;
        else if (line != header)
          throw InputError({{name + ":1", line.substr(0, 60),
                             "differs from the header of " + shards.front().first +
                                 ": the shards are not of one study"}});
        continue;
      }
      if (line.empty()) continue;
      long run = -1;
      const auto r = std::from_chars(line.data(), line.data() + line.size(), run);
      const std::size_t cells =
          static_cast<std::size_t>(std::count(line.begin(), line.end(), ',')) + 1;
      const std::size_t want =
          static_cast<std::size_t>(std::count(header.begin(), header.end(), ',')) + 1;
      if (r.ec != std::errc() || *r.ptr != ',' || run < 0 || cells != want)
        throw InputError({{name + ":" + std::to_string(line_no), line.substr(0, 40),
                           "is not a row of this study (" + std::to_string(want) +
                               " cells, the run number first)"}});
      if (rows.count(run))
        throw InputError({{name + ":" + std::to_string(line_no), "run " + std::to_string(run),
                           "is also in " + where[run] + ": merge each shard once"}});
      rows.emplace(run, line);
      where.emplace(run, name + ":" + std::to_string(line_no));
    }
    if (line_no == 0) throw InputError({{name, "", "is empty: not a --montecarlo CSV"}});
  }
  // Every run of the study once: a gap is a shard left out.
  long expect = 0;
  for (const auto& [index, line] : rows) {
    if (index != expect)
      throw InputError(
          {{"--merge", "run " + std::to_string(expect),
            "is in none of the " + std::to_string(shards.size()) + " shards (the runs go up to " +
                std::to_string(rows.rbegin()->first) + "): is a shard missing?"}});
    ++expect;
  }
  if (header.find(",noise_seed,") == std::string::npos) {
    // A sweep: the whole sweep's file has no run column.
    if (sweep) *sweep = true;
    summary = MonteCarloSummary{};
    summary.runs = static_cast<long>(rows.size());
    std::string out = header.substr(4) + "\n";
    for (const auto& [index, line] : rows)
      out += line.substr(line.find(',') + 1) + "\n";
    return out;
  }
  if (sweep) *sweep = false;
  // The summary from the rows: parameters between "run" and "noise_seed", metrics after
  // "reason", by the header's names.
  std::vector<std::string> cols;
  for (std::size_t a = 0; a <= header.size();) {
    const std::size_t b = std::min(header.find(',', a), header.size());
    cols.push_back(header.substr(a, b - a));
    a = b + 1;
  }
  const auto at = [&](const std::string& c) {
    return static_cast<std::size_t>(std::find(cols.begin(), cols.end(), c) - cols.begin());
  };
  const std::size_t i_seed = at("noise_seed"), i_status = at("status"), i_reason = at("reason");
  MonteCarloSpec spec;
  for (std::size_t c = 1; c < i_seed && c < cols.size(); ++c)
    spec.parameters.push_back({cols[c], Distribution::kUniform, 0, 1, 0, 0, 10});
  std::vector<MonteCarloRun> runs;
  std::string out = header + "\n";
  for (const auto& [index, line] : rows) {
    out += line + "\n";
    std::vector<std::string> cells;
    for (std::size_t a = 0; a <= line.size();) {
      const std::size_t b = std::min(line.find(',', a), line.size());
      cells.push_back(line.substr(a, b - a));
      a = b + 1;
    }
    auto num = [](const std::string& t) {
      double v = kNaN;
      if (!t.empty()) std::from_chars(t.data(), t.data() + t.size(), v);
      return v;
    };
    MonteCarloRun r;
    r.index = index;
    for (std::size_t c = 1; c < i_seed; ++c)
      r.values.push_back(num(cells[c]));
    r.status = cells[i_status];
    for (const std::string& m : monteCarloMetricNames()) {
      const std::size_t c = at(m);
      r.metrics.push_back(c < cells.size() && c > i_reason ? num(cells[c]) : kNaN);
    }
    runs.push_back(std::move(r));
  }
  summary = summarizeMonteCarlo(spec, runs);
  return out;
}

std::string monteCarloSummaryToJson(const MonteCarloSummary& s, const std::string& scenario) {
  using J = nlohmann::ordered_json;
  auto num = [](double v) { return std::isfinite(v) ? J(v) : J(nullptr); };
  auto col = [&](const ColumnStats& c) {
    return J{{"n", c.n},          {"mean", num(c.mean)}, {"p5", num(c.p5)},  {"p50", num(c.p50)},
             {"p95", num(c.p95)}, {"min", num(c.min)},   {"max", num(c.max)}};
  };
  J j;
  j["scenario"] = scenario;
  j["runs"] = s.runs;
  j["status_counts"] = {{"finished", s.finished},
                        {"diverged", s.diverged},
                        {"invalid", s.invalid},
                        {"cancelled", s.cancelled}};
  j["divergence_rate"] = s.divergence_rate;
  j["divergence_rate_wilson95"] = {s.wilson95.first, s.wilson95.second};
  J params = J::object();
  for (const auto& [name, c] : s.parameters)
    params[name] = col(c);
  j["parameters"] = params;
  J metrics = J::object();
  for (const auto& [name, c] : s.metrics)
    metrics[name] = col(c);
  j["metrics"] = metrics;
  return j.dump(2) + "\n";
}

}  // namespace quadtrack
