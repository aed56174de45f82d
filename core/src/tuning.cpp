#include "quadtrack/tuning.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "quadtrack/work_pool.h"

#include "json_reader.h"
#include "quadtrack/metrics.h"
#include "quadtrack/simulation.h"

namespace quadtrack {

using detail::json;
using detail::Reader;

namespace {
const std::vector<std::pair<std::string, CostKind>> kCostKinds = {
    {"sse", CostKind::kSse}, {"rmse", CostKind::kRmse}, {"rmse_effort", CostKind::kRmseEffort}};
const std::vector<std::string> kAxisNames = {"x", "y", "z", "phi", "theta", "psi"};

int threadCount(int requested) {
  if (requested > 0) return requested;
  return std::max(1u, std::thread::hardware_concurrency());
}

/// Runs f(i) for i in [0, n) on `threads` threads of the process's persistent pool (the results
/// must not depend on the order).
void parallelFor(int n, int threads, const std::function<void(int)>& f) {
  WorkPool::shared().run(
      n, [&f](int i, int) { f(i); }, threads);
}

void readCost(Reader& parent, const char* key, CostSpec& c) {
  Reader r(parent.object(key), parent.field(key), parent.issues());
  r.choice("kind", c.kind, kCostKinds);
  if (const json* axes = r.get("axes")) {
    if (!axes->is_array()) {
      r.issues().push_back({r.field("axes"), detail::describe(*axes),
                            "wrong type: expected an array of axis names"});
    } else {
      c.axes.clear();
      for (const auto& a : *axes) {
        const std::string name = a.is_string() ? a.get<std::string>() : a.dump();
        if (std::find(kAxisNames.begin(), kAxisNames.end(), name) == kAxisNames.end()) {
          r.issues().push_back(
              {r.field("axes"), name, "must name axes among x, y, z, phi, theta, psi"});
        } else {
          c.axes.push_back(name);
        }
      }
    }
  }
  r.number("effort_weight", c.effort_weight);
  r.number("divergence_penalty", c.divergence_penalty);
}

void checkCost(const CostSpec& c, const std::string& prefix, Issues& out) {
  Checker k(prefix);
  k.nonNegative("effort_weight", c.effort_weight);
  k.positive("divergence_penalty", c.divergence_penalty);
  append(out, k.take());
}
}  // namespace

// ---------------------------------------------------------------------------------------------

Issues TuneSpec::validate(const Scenario& base) const {
  Issues out;
  if (params.empty())
    out.push_back({"parameters", "[]", "must list at least one parameter to tune"});
  const json scenario = json::parse(scenarioToJson(base));
  for (std::size_t i = 0; i < params.size(); ++i) {
    const TunableParam& p = params[i];
    const std::string f = "parameters[" + std::to_string(i) + "]";
    Checker k(f);
    k.finite("lower", p.lower);
    k.finite("upper", p.upper);
    if (std::isfinite(p.lower) && std::isfinite(p.upper) && p.lower >= p.upper)
      k.fail("lower", formatNumber(p.lower), "must be below upper = " + formatNumber(p.upper));
    if (p.log_scale && !(p.lower > 0))
      k.fail("lower", formatNumber(p.lower), "must be > 0 on a log scale");
    append(out, k.take());
    // The path must name a numeric field. Values out of the field's own range are not an
    // error here: such candidates are penalised, so the bounds may be generous.
    append(out, checkNumericPath(base, p.path, f + ".path"));
  }
  Checker k("pso");
  if (pso.swarm < 2 || pso.swarm > 10000)
    k.fail("swarm", std::to_string(pso.swarm), "must be an integer in [2, 10000]");
  if (pso.iterations < 0 || pso.iterations > 100000)
    k.fail("iterations", std::to_string(pso.iterations), "must be an integer in [0, 100000]");
  if (pso.threads < 0 || pso.threads > 256)
    k.fail("threads", std::to_string(pso.threads), "must be in [0, 256] (0 = all cores)");
  k.inRange("inertia", pso.inertia, 0, 1.5);
  k.inRange("cognitive", pso.cognitive, 0, 5);
  k.inRange("social", pso.social, 0, 5);
  append(out, k.take());
  checkCost(cost, "cost", out);
  return out;
}

TuneSpec tuneSpecFromJson(const std::string& text, const std::string& source) {
  const json j = detail::parseJsonText(text, source);
  TuneSpec spec;
  Issues issues;
  {
    Reader top(&j, "", issues);
    if (const json* ps = top.get("parameters", true)) {
      if (!ps->is_array()) {
        issues.push_back({"parameters", detail::describe(*ps), "wrong type: expected an array"});
      } else {
        for (std::size_t i = 0; i < ps->size(); ++i) {
          TunableParam p;
          Reader r(&(*ps)[i], "parameters[" + std::to_string(i) + "]", issues);
          r.string("path", p.path, true);
          r.number("lower", p.lower, false, true);
          r.number("upper", p.upper, false, true);
          r.boolean("log", p.log_scale);
          r.boolean("integer", p.integer);
          p.integer = p.integer || isIntegerParam(p.path);  // horizons stay integers
          spec.params.push_back(p);
        }
      }
    }
    readCost(top, "cost", spec.cost);
    Reader r(top.object("pso"), "pso", issues);
    r.integer("swarm", spec.pso.swarm);
    r.integer("iterations", spec.pso.iterations);
    int seed = static_cast<int>(spec.pso.seed);
    r.integer("seed", seed);
    if (seed < 0) issues.push_back({"pso.seed", std::to_string(seed), "must be >= 0"});
    spec.pso.seed = static_cast<std::uint64_t>(std::max(0, seed));
    r.number("inertia", spec.pso.inertia);
    r.number("cognitive", spec.pso.cognitive);
    r.number("social", spec.pso.social);
    r.integer("threads", spec.pso.threads);
  }
  if (!issues.empty()) throw InputError(std::move(issues));
  return spec;
}

// ---------------------------------------------------------------------------------------------

namespace {
/// A cost needs the metrics only: computed on the fly, nothing of the run is kept.
class MetricsOnly final : public SampleSink {
 public:
  explicit MetricsOnly(const Scenario& s) : metrics(s) {}
  void logged(const Sample&) override {}
  void metric(const Sample& s) override { metrics.add(s); }
  MetricsAccumulator metrics;
};
}  // namespace

CostResult evaluateCost(const Scenario& s, const CostSpec& c, const std::atomic<bool>* cancel) {
  CostResult out;
  MetricsOnly sink(s);
  Simulation sim(s, &sink);
  while (sim.status() == RunStatus::kRunning) {
    sim.advance(2000);  // check for cancellation every 2 s of flight (a few ms of work)
    if (cancel && cancel->load(std::memory_order_relaxed)) {
      out.cancelled = true;
      out.cost = c.divergence_penalty;
      return out;
    }
  }
  if (sim.status() == RunStatus::kDiverged) {
    out.diverged = true;
    out.cost = c.divergence_penalty;
    out.reason = sim.reason();
    return out;
  }
  const Summary sum = summarize(sim, sink.metrics, 0);
  auto selected = [&](const AxisMetrics& a) {
    return c.axes.empty() || std::find(c.axes.begin(), c.axes.end(), a.axis) != c.axes.end();
  };
  if (c.kind == CostKind::kSse) {
    double total = 0;
    for (const AxisMetrics& a : sum.axes)
      if (selected(a)) total += a.sse;
    out.cost = total;
  } else {
    double rmse = 0;
    if (c.axes.empty() && sum.rmse_pos) {
      rmse = *sum.rmse_pos;
    } else {
      double sq = 0;
      for (const AxisMetrics& a : sum.axes)
        if (selected(a)) sq += a.rmse * a.rmse;
      rmse = std::sqrt(sq);
    }
    out.cost = rmse + (c.kind == CostKind::kRmseEffort ? c.effort_weight * sum.control_effort : 0);
  }
  if (!std::isfinite(out.cost)) {
    out.cost = c.divergence_penalty;
    out.diverged = true;
    out.reason = "non-finite cost";
  }
  return out;
}

Scenario withParams(const Scenario& base, const std::vector<TunableParam>& params,
                    const std::vector<double>& values) {
  // One transaction for all the values (integer fields are rounded), then one validation.
  std::vector<std::pair<ParamRef, double>> set;
  for (std::size_t i = 0; i < params.size(); ++i)
    set.emplace_back(resolveParam(params[i].path, "parameter"),
                     params[i].integer ? std::round(values[i]) : values[i]);
  return withNumbers(base, set);
}

Issues checkNumericPath(const Scenario&, const std::string& path, const std::string& field) {
  try {
    const ParamRef r = resolveParam(path, field);
    if (!r.spec->numeric())
      return {{field, path,
               "is not a numeric scenario field (it holds a " +
                   std::string(r.spec->kind == ParamKind::kChoice ? "choice" : "text") + ")"}};
    if (r.index < 0 && r.spec->size > 1)
      return {{field, path, "is an array: name one element, e.g. " + r.spec->elementPath(0)}};
    return {};
  } catch (const InputError& e) {
    const Issue& first = e.issues().front();
    return {{field, path, "is not a numeric scenario field: " + first.allowed}};
  }
}

std::vector<double> paramValues(const Scenario& s, const std::vector<TunableParam>& params) {
  std::vector<double> out;
  for (const TunableParam& p : params) {
    try {
      out.push_back(paramNumber(s, resolveParam(p.path)));
    } catch (const InputError&) {
      out.push_back(std::nan(""));
    }
  }
  return out;
}

bool isIntegerParam(const std::string& path) {
  try {
    return resolveParam(path).spec->kind == ParamKind::kInteger;
  } catch (const InputError&) {
    return false;
  }
}

// ---------------------------------------------------------------------------------------------

PsoResult particleSwarm(const std::function<double(const std::vector<double>&)>& f,
                        const std::vector<double>& lo, const std::vector<double>& hi,
                        const PsoSettings& s, const std::vector<double>* start,
                        const std::function<void(const PsoProgress&)>& progress,
                        const std::atomic<bool>* cancel) {
  const std::size_t D = lo.size();
  const int N = s.swarm;
  std::mt19937_64 rng(s.seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::vector<std::vector<double>> x(N, std::vector<double>(D)), v = x, pbest = x;
  std::vector<double> pcost(N), cost(N);
  for (int i = 0; i < N; ++i)
    for (std::size_t d = 0; d < D; ++d) {
      const double span = hi[d] - lo[d];
      x[i][d] = (i == 0 && start) ? std::clamp((*start)[d], lo[d], hi[d]) : lo[d] + u01(rng) * span;
      v[i][d] = (u01(rng) - 0.5) * 0.2 * span;
    }
  PsoResult out;
  const int threads = threadCount(s.threads);
  auto evaluateAll = [&] {
    parallelFor(N, threads, [&](int i) { cost[i] = f(x[i]); });
    out.evaluations += N;
  };
  auto cancelled = [&] { return cancel && cancel->load(std::memory_order_relaxed); };

  evaluateAll();
  int gbest = 0;
  for (int i = 0; i < N; ++i) {
    pbest[i] = x[i];
    pcost[i] = cost[i];
    if (cost[i] < pcost[gbest]) gbest = i;
  }
  out.history.push_back(pcost[gbest]);
  if (progress) progress({0, s.iterations, pcost[gbest], out.evaluations});
  std::vector<double> g = pbest[gbest];
  double gcost = pcost[gbest];
  for (int it = 1; it <= s.iterations && !cancelled(); ++it) {
    // Synchronous PSO: every particle moves towards the best known before this iteration.
    for (int i = 0; i < N; ++i)
      for (std::size_t d = 0; d < D; ++d) {
        const double span = hi[d] - lo[d];
        const double r1 = u01(rng), r2 = u01(rng);
        double vel = s.inertia * v[i][d] + s.cognitive * r1 * (pbest[i][d] - x[i][d]) +
                     s.social * r2 * (g[d] - x[i][d]);
        vel = std::clamp(vel, -span, span);
        double pos = x[i][d] + vel;
        if (pos < lo[d] || pos > hi[d]) {
          pos = std::clamp(pos, lo[d], hi[d]);
          vel = 0;  // absorbing walls
        }
        x[i][d] = pos;
        v[i][d] = vel;
      }
    evaluateAll();
    if (cancelled()) break;  // this iteration's costs may be penalties of cancelled runs
    for (int i = 0; i < N; ++i)
      if (cost[i] < pcost[i]) {
        pcost[i] = cost[i];
        pbest[i] = x[i];
        if (cost[i] < gcost) {
          gcost = cost[i];
          g = x[i];
        }
      }
    out.history.push_back(gcost);
    if (progress) progress({it, s.iterations, gcost, out.evaluations});
  }
  out.cancelled = cancelled();
  out.best_x = g;
  out.best_cost = gcost;
  return out;
}

TuneResult tune(const Scenario& base, const TuneSpec& spec,
                const std::function<void(const PsoProgress&)>& progress,
                const std::atomic<bool>* cancel) {
  const std::size_t D = spec.params.size();
  std::vector<double> lo(D), hi(D), start(D);
  TuneResult out;
  out.initial_values = paramValues(base, spec.params);
  auto toSearch = [&](std::size_t d, double v) {
    return spec.params[d].log_scale ? std::log10(std::max(v, 1e-300)) : v;
  };
  auto toNatural = [&](std::size_t d, double s) {
    return spec.params[d].log_scale ? std::pow(10.0, s) : s;
  };
  for (std::size_t d = 0; d < D; ++d) {
    lo[d] = toSearch(d, spec.params[d].lower);
    hi[d] = toSearch(d, spec.params[d].upper);
    start[d] = toSearch(d, out.initial_values[d]);
  }
  std::atomic<long> penalised{0};
  auto natural = [&](const std::vector<double>& xs) {
    std::vector<double> vals(D);
    for (std::size_t d = 0; d < D; ++d)
      vals[d] = toNatural(d, xs[d]);
    return vals;
  };
  auto cost = [&](const std::vector<double>& xs) {
    if (cancel && cancel->load(std::memory_order_relaxed)) return spec.cost.divergence_penalty;
    try {
      const CostResult c =
          evaluateCost(withParams(base, spec.params, natural(xs)), spec.cost, cancel);
      if (c.diverged) ++penalised;
      return c.cost;
    } catch (const InputError&) {
      ++penalised;  // e.g. hc > hp: an invalid candidate is penalised, not fatal
      return spec.cost.divergence_penalty;
    }
  };
  out.initial_cost = cost(start);
  const PsoResult r = particleSwarm(cost, lo, hi, spec.pso, &start, progress, cancel);
  out.cancelled = r.cancelled;
  out.history = r.history;
  out.evaluations = r.evaluations + 1;
  out.penalised = penalised.load();
  // Never worse than the start (particle 0 starts there, unless the start is out of bounds).
  if (r.best_cost <= out.initial_cost || !std::isfinite(out.initial_cost)) {
    out.best_cost = r.best_cost;
    out.best_values = natural(r.best_x);
    for (std::size_t d = 0; d < D; ++d)
      if (spec.params[d].integer) out.best_values[d] = std::round(out.best_values[d]);
  } else {
    out.best_cost = out.initial_cost;
    out.best_values = out.initial_values;
  }
  out.best = withParams(base, spec.params, out.best_values);
  return out;
}

std::string tuneResultToJson(const TuneResult& r, const TuneSpec& spec) {
  nlohmann::ordered_json j;
  j["status"] = r.cancelled ? "cancelled" : "finished";
  j["initial_cost"] = r.initial_cost;
  j["best_cost"] = r.best_cost;
  j["improvement_pct"] = r.initial_cost > 0 ? 100.0 * (1 - r.best_cost / r.initial_cost) : 0.0;
  nlohmann::ordered_json params = nlohmann::ordered_json::array();
  for (std::size_t i = 0; i < spec.params.size(); ++i)
    params.push_back({{"path", spec.params[i].path},
                      {"initial", r.initial_values[i]},
                      {"best", r.best_values[i]}});
  j["parameters"] = params;
  j["evaluations"] = r.evaluations;
  j["penalised"] = r.penalised;
  j["history"] = r.history;
  return j.dump(2) + "\n";
}

// ---------------------------------------------------------------------------------------------

SweepSpec sweepSpecFromJson(const std::string& text, const std::string& source) {
  const json j = detail::parseJsonText(text, source);
  SweepSpec spec;
  Issues issues;
  {
    Reader top(&j, "", issues);
    if (const json* ps = top.get("parameters", true)) {
      if (!ps->is_array() || ps->empty() || ps->size() > 2) {
        issues.push_back(
            {"parameters", detail::describe(*ps), "must be an array of one or two parameters"});
      } else {
        for (std::size_t i = 0; i < ps->size(); ++i) {
          SweepAxis a;
          const std::string f = "parameters[" + std::to_string(i) + "]";
          Reader r(&(*ps)[i], f, issues);
          r.string("path", a.path, true);
          double from = 0, to = 0;
          int steps = 0;
          bool log = false;
          if (const json* vals = r.get("values")) {
            if (!vals->is_array() || vals->empty()) {
              issues.push_back(
                  {f + ".values", detail::describe(*vals), "must be a non-empty array of numbers"});
            } else {
              for (const auto& v : *vals) {
                if (v.is_number())
                  a.values.push_back(v.get<double>());
                else
                  issues.push_back({f + ".values", detail::describe(v), "must hold numbers only"});
              }
            }
          }
          r.number("from", from);
          r.number("to", to);
          const std::size_t before_steps = issues.size();
          r.integer("steps", steps);
          const bool steps_read = issues.size() == before_steps;
          r.boolean("log", log);
          if (a.values.empty() && !r.get("values") && steps_read) {
            if (steps < 2 || steps > 10000) {
              issues.push_back({f + ".steps", std::to_string(steps),
                                "must be an integer in [2, 10000] (or give \"values\")"});
            } else if (!(from < to)) {
              issues.push_back(
                  {f + ".from", formatNumber(from), "must be below to = " + formatNumber(to)});
            } else if (log && !(from > 0)) {
              issues.push_back({f + ".from", formatNumber(from), "must be > 0 on a log scale"});
            } else {
              for (int k = 0; k < steps; ++k) {
                const double t = static_cast<double>(k) / (steps - 1);
                a.values.push_back(log ? from * std::pow(to / from, t) : from + t * (to - from));
              }
            }
          }
          if (isIntegerParam(a.path)) {
            // An integer field takes integer values: round, and drop the repeats that makes.
            for (double& v : a.values)
              v = std::round(v);
            a.values.erase(std::unique(a.values.begin(), a.values.end()), a.values.end());
          }
          spec.axes.push_back(a);
        }
      }
    }
    readCost(top, "cost", spec.cost);
    top.boolean("confirm_large", spec.confirm_large);
    top.integer("threads", spec.threads);
    if (spec.threads < 0 || spec.threads > 256)
      issues.push_back({"threads", std::to_string(spec.threads),
                        "must be an integer in [0, 256] (0 = all cores)"});
  }
  const long runs = issues.empty() ? sweepRuns(spec) : 0;
  if (runs > kHardMaxSweepRuns)
    issues.push_back({"parameters", std::to_string(runs) + " runs",
                      "is more than the limit of " + std::to_string(kHardMaxSweepRuns) +
                          " runs of one sweep, confirmed or not"});
  else if (issues.empty() && runs > kMaxSweepRuns && !spec.confirm_large)
    issues.push_back({"parameters", std::to_string(runs) + " runs",
                      "is more than " + std::to_string(kMaxSweepRuns) +
                          " runs; set \"confirm_large\": true to run it anyway"});
  if (!issues.empty()) throw InputError(std::move(issues));
  return spec;
}

long sweepRuns(const SweepSpec& spec) {
  long runs = 1;
  for (const auto& a : spec.axes)
    runs *= static_cast<long>(std::max<std::size_t>(1, a.values.size()));
  return runs;
}

void sweepStream(const Scenario& base, const SweepSpec& spec,
                 const std::function<void(long, const SweepPoint&)>& row,
                 const std::function<void(long, long)>& progress, const std::atomic<bool>* cancel,
                 int shard_k, int shard_n) {
  if (!(shard_n >= 1 && shard_k >= 1 && shard_k <= shard_n))
    throw std::invalid_argument("sweepStream: shard k/n needs 1 <= k <= n");
  const long grid = sweepRuns(spec);
  const long first = shard_k - 1;
  // The points of this shard: first, first + n, ... (all of them for 1/1).
  const long total = grid > first ? (grid - first + shard_n - 1) / shard_n : 0;
  const std::size_t n1 = spec.axes.size() > 1 ? spec.axes[1].values.size() : 1;
  auto valuesAt = [&](long index) {
    std::vector<double> v{spec.axes[0].values[static_cast<std::size_t>(index) / n1]};
    if (spec.axes.size() > 1)
      v.push_back(spec.axes[1].values[static_cast<std::size_t>(index) % n1]);
    return v;
  };
  std::vector<TunableParam> params;
  for (const auto& a : spec.axes)
    params.push_back({a.path, 0, 1, false, isIntegerParam(a.path)});
  std::mutex mutex;  // guards the reorder buffer and the callbacks
  std::map<long, SweepPoint> ahead;
  long next = 0, done = 0;
  parallelFor(static_cast<int>(total), threadCount(spec.threads), [&](int j) {
    const long i = first + static_cast<long>(j) * shard_n;  // the grid index
    SweepPoint p;
    p.values = valuesAt(i);
    if (cancel && cancel->load()) {
      p.cost.cancelled = true;
    } else {
      try {
        p.cost = evaluateCost(withParams(base, params, p.values), spec.cost, cancel);
      } catch (const InputError& e) {
        p.cost = {spec.cost.divergence_penalty, true, false, e.issues().front().message()};
      }
    }
    const std::lock_guard<std::mutex> lock(mutex);
    ahead.emplace(j, std::move(p));
    for (auto it = ahead.begin(); it != ahead.end() && it->first == next; it = ahead.erase(it)) {
      if (row) row(first + next * shard_n, it->second);
      ++next;
    }
    ++done;
    if (progress) progress(done, total);
  });
}

std::vector<SweepPoint> sweep(const Scenario& base, const SweepSpec& spec,
                              const std::function<void(long, long)>& progress,
                              const std::atomic<bool>* cancel) {
  std::vector<SweepPoint> points(static_cast<std::size_t>(sweepRuns(spec)));
  sweepStream(
      base, spec, [&](long i, const SweepPoint& p) { points[static_cast<std::size_t>(i)] = p; },
      progress, cancel);
  return points;
}

std::string sweepCsvHeader(const SweepSpec& spec) {
  std::string out;
  for (const auto& a : spec.axes)
    out += a.path + ",";
  out += "cost,status,reason\n";
  return out;
}

void appendSweepRow(std::string& out, const SweepPoint& p) {
  for (double v : p.values)
    out += formatNumber(v) + ",";
  out += formatNumber(p.cost.cost) + ",";
  out += p.cost.cancelled ? "cancelled" : p.cost.diverged ? "penalised" : "ok";
  std::string reason = p.cost.reason;
  std::replace(reason.begin(), reason.end(), ',', ';');
  out += "," + reason + "\n";
}

std::string sweepToCsv(const SweepSpec& spec, const std::vector<SweepPoint>& points) {
  std::string out = sweepCsvHeader(spec);
  for (const SweepPoint& p : points)
    appendSweepRow(out, p);
  return out;
}

}  // namespace quadtrack
