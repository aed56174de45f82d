#include "quadtrack/report.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>

#include "presets.h"
#include "quadtrack/analysis.h"
#include "quadtrack/controllers.h"
#include "quadtrack/metrics.h"
#include "quadtrack/output.h"
#include "quadtrack/parameters.h"
#include "quadtrack/simulation.h"
#include "quadtrack/tuning.h"
#include "quadtrack/validation.h"

namespace quadtrack {

const std::vector<std::pair<std::string, std::string>>& bundledTuningSpecs() {
  static const std::vector<std::pair<std::string, std::string>> specs = [] {
    std::vector<std::pair<std::string, std::string>> v;
    for (const detail::PresetText& t : detail::kTuningSpecs)
      v.emplace_back(t.name, t.json);
    return v;
  }();
  return specs;
}

const std::string& modelDocument() {
  static const std::string text = detail::kModelDocument;
  return text;
}

namespace {

using doc::Figure;
using doc::Plot;
using doc::Series;
using doc::Table;
using Clock = std::chrono::steady_clock;

std::string num(double v, int digits = 4) {
  return doc::formatNumber(v, digits);
}

/// One flown scenario: its description, its log and its metrics.
struct Flight {
  Scenario sc;
  std::string how;  ///< how it was made: "preset mpc-circle", "pid-roll with pid.table_row=row3"
  std::vector<Sample> log;
  Summary summary;
  double wall_s = 0;
};

/// What a report keeps of a run: every k-th logged row (at most kMaxRows, more than a figure can
/// show) and the metrics computed on the fly, so memory stays bounded for any duration (a 1e6 s
/// scenario included); the metrics are those of the whole run, bit for bit (metrics.h).
class ReportSink : public SampleSink {
 public:
  static constexpr long kMaxRows = 20000;
  ReportSink(const Scenario& sc, std::vector<Sample>& rows) : metrics(sc), rows_(rows) {
    const double expected = sc.duration_s / sc.log_interval_s + 1;
    stride_ = std::max<long>(1, static_cast<long>(std::ceil(expected / kMaxRows)));
  }
  void logged(const Sample& s) override {
    if (n_++ % stride_ == 0) rows_.push_back(s);
    last_ = s;
  }
  void metric(const Sample& s) override { metrics.add(s); }
  /// The last row always closes the plot.
  void finish() {
    if (n_ > 0 && (n_ - 1) % stride_ != 0) rows_.push_back(last_);
  }
  MetricsAccumulator metrics;

 private:
  std::vector<Sample>& rows_;
  long stride_ = 1, n_ = 0;
  Sample last_{};
};

Flight fly(const Scenario& sc, std::string how) {
  Flight f;
  f.sc = sc;
  f.how = std::move(how);
  ReportSink sink(sc, f.log);
  const auto t0 = Clock::now();
  Simulation sim(sc, &sink);
  sim.run();
  f.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  sink.finish();
  f.summary = summarize(sim, sink.metrics, f.wall_s);
  return f;
}

const AxisMetrics* axis(const Summary& s, const std::string& name) {
  for (const AxisMetrics& a : s.axes)
    if (a.axis == name) return &a;
  return nullptr;
}

// ---- the plotted variables -------------------------------------------------------------------

struct Var {
  const char* key;
  int idx;
  const char* label;  ///< axis label with unit
  int ref_kind;       ///< 0: pos_ref, 1: euler_ref
  int ref_axis;
};

constexpr std::array<Var, 6> kVars = {{{"x", ix::x, "x [m]", 0, 0},
                                       {"y", ix::y, "y [m]", 0, 1},
                                       {"z", ix::z, "z [m]", 0, 2},
                                       {"phi", ix::phi, "φ [rad]", 1, 0},
                                       {"theta", ix::theta, "θ [rad]", 1, 1},
                                       {"psi", ix::psi, "ψ [rad]", 1, 2}}};

const Var& var(const std::string& key) {
  for (const Var& v : kVars)
    if (key == v.key) return v;
  return kVars[0];
}

const char* symbol(const std::string& key) {
  if (key == "phi") return "φ";
  if (key == "theta") return "θ";
  if (key == "psi") return "ψ";
  return key == "x" ? "x" : key == "y" ? "y" : "z";
}

Plot timePlot(const Flight& f, const std::string& key) {
  const Var& v = var(key);
  Plot p;
  p.title = symbol(key);
  p.x_label = "t [s]";
  p.y_label = v.label;
  Series flown, ref;
  flown.label = "flown";
  ref.label = "reference";
  ref.colour = 1;
  ref.dashed = true;
  bool has_ref = false;
  for (const Sample& s : f.log) {
    flown.x.push_back(s.t);
    flown.y.push_back(s.s[v.idx]);
    const double r = v.ref_kind == 0 ? s.pos_ref[v.ref_axis] : s.euler_ref[v.ref_axis];
    ref.x.push_back(s.t);
    ref.y.push_back(r);
    has_ref = has_ref || std::isfinite(r);
  }
  p.series.push_back(std::move(flown));
  if (has_ref) p.series.push_back(std::move(ref));
  return p;
}

Figure pairFigure(const Flight& f, const std::string& caption, const std::string& a,
                  const std::string& b) {
  Figure fig;
  fig.caption = caption;
  fig.panels.push_back(timePlot(f, a));
  if (!b.empty()) fig.panels.push_back(timePlot(f, b));
  return fig;
}

/// The flight in space: an isometric view of (x, y, z) and the top view, reference dashed.
Figure spaceFigure(const Flight& f, const std::string& caption) {
  Series flown, ref;
  flown.label = "flown";
  ref.label = "reference";
  ref.colour = 1;
  ref.dashed = true;
  bool has_ref = false;
  for (const Sample& s : f.log) {
    flown.x.push_back(s.s[ix::x]);
    flown.y.push_back(s.s[ix::y]);
    flown.z.push_back(s.s[ix::z]);
    ref.x.push_back(s.pos_ref[0]);
    ref.y.push_back(s.pos_ref[1]);
    ref.z.push_back(s.pos_ref[2]);
    has_ref = has_ref || std::isfinite(s.pos_ref[0]);
  }
  Plot iso;
  iso.kind = doc::PlotKind::kIsometric;
  iso.title = "in space";
  iso.x_label = "x [m]";
  iso.y_label = "y [m]";
  iso.z_label = "z [m]";
  iso.series.push_back(flown);
  if (has_ref) iso.series.push_back(ref);
  Plot top;
  top.title = "top view";
  top.x_label = "x [m]";
  top.y_label = "y [m]";
  top.equal_axes = true;
  Series tf = flown, tr = ref;
  tf.z.clear();
  tr.x = ref.x;
  tr.y = ref.y;
  tr.z.clear();
  top.series.push_back(std::move(tf));
  if (has_ref) top.series.push_back(std::move(tr));
  Figure fig;
  fig.caption = caption;
  fig.panels.push_back(std::move(iso));
  fig.panels.push_back(std::move(top));
  return fig;
}

Figure rotorFigure(const Flight& f, const std::string& caption) {
  Plot p;
  p.title = "rotor speeds";
  p.x_label = "t [s]";
  p.y_label = "Ω [rad/s]";
  for (int i = 0; i < 4; ++i) {
    Series s;
    s.label = "Ω" + std::to_string(i + 1);
    s.colour = i == 1 ? 4 : (i == 0 ? 0 : i);
    for (const Sample& q : f.log) {
      s.x.push_back(q.t);
      s.y.push_back(q.omega[i]);
    }
    p.series.push_back(std::move(s));
  }
  Figure fig;
  fig.caption = caption;
  fig.panels.push_back(std::move(p));
  return fig;
}

// ---- measurements for the claims -------------------------------------------------------------

double maxAbs(const Flight& f, int idx, double from = -1, double to = 1e300, double about = 0) {
  double m = 0;
  for (const Sample& s : f.log)
    if (s.t >= from && s.t <= to) m = std::max(m, std::abs(s.s[idx] - about));
  return m;
}

double first(const Flight& f, int idx) {
  return f.log.empty() ? 0 : f.log.front().s[idx];
}

double last(const Flight& f, int idx) {
  return f.log.empty() ? 0 : f.log.back().s[idx];
}

/// Largest decrease between consecutive samples (0 for a nondecreasing signal).
double largestDrop(const Flight& f, int idx) {
  double d = 0;
  for (std::size_t i = 1; i < f.log.size(); ++i)
    d = std::max(d, f.log[i - 1].s[idx] - f.log[i].s[idx]);
  return d;
}

/// Sign changes of a signal over [from, to] (ignoring |v| below `dead`): how often it rings.
int signChanges(const Flight& f, int idx, double from, double to, double dead) {
  int n = 0, sign = 0;
  for (const Sample& s : f.log) {
    if (s.t < from || s.t > to) continue;
    const double v = s.s[idx];
    if (std::abs(v) < dead) continue;
    const int sg = v > 0 ? 1 : -1;
    if (sign != 0 && sg != sign) ++n;
    sign = sg;
  }
  return n;
}

/// Largest Euclidean position error to the reference for t >= from [m].
double maxPositionError(const Flight& f, double from) {
  double m = 0;
  for (const Sample& s : f.log) {
    if (s.t < from) continue;
    const Eigen::Vector3d p(s.s[ix::x], s.s[ix::y], s.s[ix::z]);
    if (s.pos_ref.allFinite()) m = std::max(m, (p - s.pos_ref).norm());
  }
  return m;
}

std::string statusText(const Flight& f) {
  return std::string(toString(f.summary.status)) +
         (f.summary.status == RunStatus::kDiverged ? " (" + f.summary.reason + ")" : "");
}

// ---- the claims table --------------------------------------------------------------------------

class Claims {
 public:
  void add(std::string section, std::string figures, std::string statement, std::string criterion,
           std::string measured, bool pass) {
    claims_.push_back({std::move(section), std::move(figures), std::move(statement),
                       std::move(criterion), std::move(measured), pass});
  }
  const std::vector<Claim>& all() const { return claims_; }
  Table table(const std::string& section_prefix) const {
    Table t;
    t.header = {"§", "figures", "the thesis says", "checked as", "measured", "result"};
    for (const Claim& c : claims_) {
      if (c.section.rfind(section_prefix, 0) != 0) continue;
      t.rows.push_back(
          {c.section, c.figures, c.statement, c.criterion, c.measured, c.pass ? "PASS" : "FAIL"});
    }
    return t;
  }

 private:
  std::vector<Claim> claims_;
};

void progress(const ReportOptions& o, const std::string& what) {
  if (o.progress) o.progress(what);
}

Scenario presetOrThrow(const std::string& name) {
  std::optional<Scenario> sc = preset(name);
  if (!sc) throw InputError({{"report", name, "is not a bundled preset"}});
  return *sc;
}

// ---- §5.1 ------------------------------------------------------------------------------------

/// One section of §5.1 or §5.2: its preset, its three two-panel figures and their captions.
struct SectionCase {
  const char* preset;
  const char* section;
  const char* title;                   // the heading after the section number
  const char* command;                 // §5.1: "Throttle command", the captions' "for the ..."
  std::array<const char*, 3> figures;  // "5.2", ...
  std::array<const char*, 3> pair_a;   // first panel of each figure
  std::array<const char*, 3> pair_b;   // second panel
};

const std::array<SectionCase, 4> kOpenLoop = {{
    {"openloop-throttle",
     "5.1.1",
     "Throttle command",
     "Throttle command",
     {"5.2", "5.3", "5.4"},
     {"z", "x", "y"},
     {"psi", "phi", "theta"}},
    {"openloop-roll",
     "5.1.2",
     "Roll command",
     "Roll command",
     {"5.5", "5.6", "5.7"},
     {"z", "y", "x"},
     {"psi", "phi", "theta"}},
    {"openloop-pitch",
     "5.1.3",
     "Pitch command",
     "Pitch command",
     {"5.8", "5.9", "5.10"},
     {"z", "x", "y"},
     {"psi", "theta", "phi"}},
    {"openloop-yaw",
     "5.1.4",
     "Yaw command",
     "Yaw command",
     {"5.11", "5.12", "5.13"},
     {"z", "x", "y"},
     {"psi", "theta", "phi"}},
}};

std::string pairCaption(const char* figure, const std::string& a, const std::string& b,
                        const std::string& what) {
  return "Figure " + std::string(figure) + ": response of " + symbol(a) + " and " + symbol(b) +
         (what.empty() ? "" : " for the " + what);
}

void openLoopClaims(const Flight& f, const SectionCase& c, Claims& claims) {
  const std::string s = c.section;
  const std::string figs = std::string(c.figures[0]) + "–" + c.figures[2];
  const double tiny = 1e-9;
  if (s == "5.1.1") {
    const double others = std::max({maxAbs(f, ix::x), maxAbs(f, ix::y), maxAbs(f, ix::phi),
                                    maxAbs(f, ix::theta), maxAbs(f, ix::psi)});
    claims.add(s, figs, "Only the height z changes; x, y, φ, θ, ψ stay unchanged",
               "max |x|, |y|, |φ|, |θ|, |ψ| ≤ 1e-9", "max " + num(others, 3), others <= tiny);
    const double rise = last(f, ix::z) - first(f, ix::z);
    claims.add(s, "5.2", "The height increases over time: the quadrotor moves upwards",
               "z(end) > z(0) and z never decreases",
               "z: " + num(first(f, ix::z)) + " → " + num(last(f, ix::z)) + " m",
               rise > 0 && largestDrop(f, ix::z) <= 0);
    return;
  }
  if (s == "5.1.2" || s == "5.1.3") {
    const bool roll = s == "5.1.2";
    const int ang = roll ? ix::phi : ix::theta, other = roll ? ix::theta : ix::phi;
    const int drift = roll ? ix::y : ix::x, cross = roll ? ix::x : ix::y;
    const std::string A = roll ? "φ" : "θ", O = roll ? "θ" : "φ";
    const std::string D = roll ? "y" : "x", X = roll ? "x" : "y";
    claims.add(s, figs, "The Euler angle " + A + " increases its value over time",
               A + " never decreases and |" + A + "(end)| > 0.1 rad",
               A + "(end) = " + num(last(f, ang)) + " rad",
               std::abs(last(f, ang)) > 0.1 &&
                   largestDrop(f, ang) * (last(f, ang) >= 0 ? 1 : -1) <= 1e-12);
    const double o = std::max(maxAbs(f, other), maxAbs(f, ix::psi));
    claims.add(s, figs, "The other Euler angles " + O + " and ψ remain (almost) unchanged",
               "max |" + O + "|, |ψ| ≤ 1 % of max |" + A + "|",
               "max " + num(o, 3) + " rad vs " + num(maxAbs(f, ang), 3) + " rad",
               o <= 0.01 * maxAbs(f, ang));
    const double dz = maxAbs(f, ix::z, -1, 1e300, first(f, ix::z));
    claims.add(s, figs, "The height z remains unchanged", "max |z − z(0)| ≤ 1 cm",
               "max |Δz| = " + num(dz, 3) + " m", dz <= 0.01);
    claims.add(
        s, figs, "The tilt results in motion along " + D,
        "|" + D + "(end)| > 0.1 m and |" + X + "| ≤ 1 % of it",
        D + "(end) = " + num(last(f, drift)) + " m, max |" + X + "| = " + num(maxAbs(f, cross), 3) +
            " m",
        std::abs(last(f, drift)) > 0.1 && maxAbs(f, cross) <= 0.01 * std::abs(last(f, drift)));
    return;
  }
  // 5.1.4 yaw
  claims.add(s, "5.11", "The quadrotor changes its angle ψ over time (turns about z)",
             "ψ never decreases and ψ(end) > 0.1 rad", "ψ(end) = " + num(last(f, ix::psi)) + " rad",
             last(f, ix::psi) > 0.1 && largestDrop(f, ix::psi) <= 0);
  const double dz = last(f, ix::z) - first(f, ix::z);
  claims.add(s, "5.11", "Performing this change in ψ leads to a change in altitude z",
             "|z(end) − z(0)| > 1 cm", "Δz = " + num(dz) + " m", std::abs(dz) > 0.01);
  const double others =
      std::max({maxAbs(f, ix::x), maxAbs(f, ix::y), maxAbs(f, ix::phi), maxAbs(f, ix::theta)});
  claims.add(s, "5.12, 5.13", "The other parameters x, y, φ, θ remain unchanged",
             "max |x|, |y|, |φ|, |θ| ≤ 1e-9", "max " + num(others, 3), others <= tiny);
}

// ---- §5.2 ------------------------------------------------------------------------------------

const std::array<SectionCase, 5> kPid = {{
    {"pid-altitude",
     "5.2.1",
     "Reaching a certain altitude z",
     "",
     {"5.14", "5.15", "5.16"},
     {"z", "x", "y"},
     {"psi", "theta", "phi"}},
    {"pid-roll",
     "5.2.2",
     "Reaching a certain Euler angle φ",
     "",
     {"5.17", "5.18", "5.19"},
     {"z", "x", "y"},
     {"psi", "theta", "phi"}},
    {"pid-pitch",
     "5.2.3",
     "Reaching a certain Euler angle θ",
     "",
     {"5.20", "5.21", "5.22"},
     {"z", "x", "y"},
     {"psi", "theta", "phi"}},
    {"pid-yaw",
     "5.2.4",
     "Reaching a certain Euler angle ψ",
     "",
     {"5.23", "5.24", "5.25"},
     {"z", "x", "y"},
     {"psi", "theta", "phi"}},
    {"pid-combined",
     "5.2.5",
     "Reaching a complex set of desired values",
     "",
     {"5.26", "5.27", "5.28"},
     {"z", "x", "phi"},
     {"psi", "theta", "y"}},
}};

void pidClaims(const Flight& f, const SectionCase& c, Claims& claims) {
  const std::string s = c.section;
  const std::string figs = std::string(c.figures[0]) + "–" + c.figures[2];
  const Scenario& sc = f.sc;
  const double targets[4] = {sc.reference.setpoint.position_m[2],
                             sc.reference.setpoint.euler_rad[0], sc.reference.setpoint.euler_rad[1],
                             sc.reference.setpoint.euler_rad[2]};
  const char* names[4] = {"z", "phi", "theta", "psi"};
  const int idx[4] = {ix::z, ix::phi, ix::theta, ix::psi};
  const char* units[4] = {"m", "rad", "rad", "rad"};
  for (int k = 0; k < 4; ++k) {
    const double start = first(f, idx[k]);
    const double step = targets[k] - start;
    if (std::abs(step) < 1e-12) {
      // An axis that is not stepped is held where it started.
      const double dev = maxAbs(f, idx[k], -1, 1e300, start);
      const double tol = k == 0 ? 0.02 : 1e-3;  // 2 cm; 1 mrad
      claims.add(
          s, figs, std::string(symbol(names[k])) + " is held at " + num(start) + " " + units[k],
          "max deviation ≤ " + num(tol) + " " + units[k], num(dev, 3) + " " + units[k], dev <= tol);
      continue;
    }
    const AxisMetrics* a = axis(f.summary, names[k]);
    const bool settled = a && a->settling_time_s && *a->settling_time_s < sc.duration_s;
    const double end_err = std::abs(last(f, idx[k]) - targets[k]);
    claims.add(s, figs,
               std::string(symbol(names[k])) + " reaches its set point " + num(targets[k]) + " " +
                   units[k],
               "settles within ±2 % of the step before the end",
               settled ? "settling " + num(*a->settling_time_s, 3) + " s, end error " +
                             num(end_err, 2) + " " + units[k]
                       : "not settled (end error " + num(end_err, 2) + " " + units[k] + ")",
               settled && end_err <= 0.02 * std::abs(step));
  }
}

// ---- §5.3 ------------------------------------------------------------------------------------

void mpcSetpointClaims(const Flight& f, Claims& claims) {
  const std::string s = "5.3.1";
  const Eigen::Vector3d target = f.sc.reference.setpoint.position_m;
  const Sample& e = f.log.back();
  const double err = (Eigen::Vector3d(e.s[ix::x], e.s[ix::y], e.s[ix::z]) - target).norm();
  claims.add(s, "5.29–5.32", "All parameters reach the set point value (9, 8, 10) m",
             "final distance to the point ≤ 1 cm", num(err, 3) + " m", err <= 0.01);
  double worst_os = 0, worst_settle = 0;
  bool all = true;
  for (const char* k : {"x", "y", "z"}) {
    const AxisMetrics* a = axis(f.summary, k);
    if (!a || !a->overshoot_pct || !a->settling_time_s) {
      all = false;
      continue;
    }
    worst_os = std::max(worst_os, *a->overshoot_pct);
    worst_settle = std::max(worst_settle, *a->settling_time_s);
  }
  claims.add(s, "5.29–5.31", "There is no maximum swing above the given value (no overshoot)",
             "overshoot of x, y, z ≤ 1 % of the step", "largest " + num(worst_os, 3) + " %",
             all && worst_os <= 1.0);
  // No ringing: the distance to the target never grows again by more than 1 mm.
  double regrow = 0, best = std::numeric_limits<double>::infinity();
  for (const Sample& q : f.log) {
    const double d = (Eigen::Vector3d(q.s[ix::x], q.s[ix::y], q.s[ix::z]) - target).norm();
    best = std::min(best, d);
    regrow = std::max(regrow, d - best);
  }
  claims.add(s, "5.29–5.31", "There are no oscillations of the responses (no ringing)",
             "the distance to the point never grows again by more than 1 mm",
             "largest regrowth " + num(regrow, 3) + " m", regrow <= 1e-3);
  claims.add(s, "5.29–5.31", "The settling time is quite small",
             "x, y, z within ±2 % of their steps within 10 s",
             "slowest " + num(worst_settle, 3) + " s", all && worst_settle <= 10.0);
}

void trackingClaims(const Flight& f, const std::string& s, const std::string& figs,
                    const std::string& what, Claims& claims) {
  const std::optional<double> ttt = f.summary.time_to_track_s;
  const double after = ttt ? maxPositionError(f, *ttt) : std::numeric_limits<double>::infinity();
  claims.add(s, figs,
             "After a short time window the quadrotor follows the " + what +
                 " smoothly (the error then stays below 5 cm)",
             "time to track (error < 5 cm from then on) ≤ 5 s",
             ttt ? num(*ttt, 3) + " s; largest error after it " + num(after, 3) + " m"
                 : std::string("never tracked"),
             ttt && *ttt <= 5.0 && after < 0.05);
  const double half = 0.5 * f.sc.duration_s;
  const double late =
      f.summary.rmse_pos_last_half.value_or(std::numeric_limits<double>::infinity());
  claims.add(s, figs, "The position error between the actual and the reference is minimised",
             "RMSE of the position over the last half ≤ 1 cm", num(late, 3) + " m", late <= 0.01);
  for (const auto& [key, name] : {std::pair{ix::phi, "φ"}, std::pair{ix::theta, "θ"}}) {
    const double early = maxAbs(f, key, 0, 5), tail = maxAbs(f, key, half);
    const int rings = signChanges(f, key, 0, 5, 1e-3);
    claims.add(
        s, figs,
        std::string(name) +
            " displays a ringing effect in the first seconds, until the "
            "quadrotor enters the trajectory",
        std::string("≥ 2 sign changes in 0–5 s and max |") + name + "| there ≥ 3× the last half's",
        std::to_string(rings) + " sign changes; " + num(early, 3) + " vs " + num(tail, 3) + " rad",
        rings >= 2 && early >= 3 * tail);
  }
  const double psi = maxAbs(f, ix::psi);
  claims.add(s, figs, "Angle ψ remains close to its reference value (0) during the simulation",
             "max |ψ| ≤ 0.01 rad", num(psi, 3) + " rad", psi <= 0.01);
}

/// A §5.1 or §5.2 section: its heading, its three figures and its claims.
void sectionFigures(doc::Document& d, const Flight& f, const SectionCase& c, const Claims& claims) {
  d.heading(2, std::string(c.section) + " " + c.title);
  for (std::size_t k = 0; k < 3; ++k)
    d.figure(pairFigure(f, pairCaption(c.figures[k], c.pair_a[k], c.pair_b[k], c.command),
                        c.pair_a[k], c.pair_b[k]));
  Table t = claims.table(c.section);
  t.caption = std::string("Claims of §") + c.section;
  d.table(std::move(t));
}

// ---- Table 5.2 -------------------------------------------------------------------------------

struct TableLoop {
  const char* name;    ///< "Height"
  const char* preset;  ///< the run whose SSE is the column
  const char* axis;
  std::array<double, 7> thesis_sse;  ///< as printed in Table 5.2
};

// The SSE columns of Table 5.2 as printed (roll and pitch share one column and one tuning).
const std::array<TableLoop, 4> kTableLoops = {{
    {"Height", "pid-altitude", "z", {780.8, 451.2, 368.2, 319.2, 277.6, 232.4, 232}},
    {"Roll", "pid-roll", "phi", {0.425, 0.422, 0.4123, 0.3978, 0.377, 0.366, 0.3634}},
    {"Pitch (the roll column)",
     "pid-pitch",
     "theta",
     {0.425, 0.422, 0.4123, 0.3978, 0.377, 0.366, 0.3634}},
    {"Yaw", "pid-yaw", "psi", {2.842, 2.792, 2.744, 2.331, 2.192, 2.185, 2.184}},
}};

std::vector<int> ranks(const std::array<double, 7>& v) {
  std::vector<int> order(7);
  for (int i = 0; i < 7; ++i)
    order[static_cast<std::size_t>(i)] = i;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return v[static_cast<std::size_t>(a)] < v[static_cast<std::size_t>(b)];
  });
  std::vector<int> r(7);
  for (int k = 0; k < 7; ++k)
    r[static_cast<std::size_t>(order[static_cast<std::size_t>(k)])] = k + 1;
  return r;
}

const PidGains& gainsOf(const PidSetpointSettings& p, const std::string& axis) {
  if (axis == "z") return p.z;
  if (axis == "phi") return p.roll;
  if (axis == "theta") return p.pitch;
  return p.yaw;
}

void table52(doc::Document& d, const ReportOptions& o, std::vector<Flight>& derived, long& runs) {
  d.heading(2, "The Table 5.2 study");
  d.paragraph(
      "Table 5.2 lists seven rows of hand-tuned PID gains with the sum of squared errors (5.1) of "
      "each loop. Every row is flown here on the §5.2 step of its loop (the row's gains in all "
      "four loops, the same initial hover at z = 1 m), and the SSE is summed over samples every "
      "0.01 s (sse_interval). The thesis does not print the sampling of (5.1), so the absolute "
      "values cannot be reproduced: a sum over samples every Δt is about ∫e² dt / Δt, and the "
      "column 'implied Δt' gives the interval at which our trajectory would produce the printed "
      "SSE. Were the thesis's trajectories ours, that interval would be the same on every row.");
  for (const TableLoop& loop : kTableLoops) {
    std::array<double, 7> ours{};
    Table t;
    t.caption = std::string("Table 5.2, ") + loop.name + ": SSE of " + symbol(loop.axis) +
                " on the " + loop.preset + " step";
    t.header = {"row",
                "P",
                "I",
                "D",
                "N",
                "SSE (thesis)",
                "SSE (ours)",
                "implied Δt [s]",
                "rank (thesis)",
                "rank (ours)"};  // rank 1 = the lowest SSE
    std::vector<std::vector<std::string>> rows;
    for (int r = 0; r < 7; ++r) {
      progress(o, "Table 5.2: " + std::string(loop.name) + ", row " + std::to_string(r + 1));
      Scenario sc = presetOrThrow(loop.preset);
      const std::string row = "row" + std::to_string(r + 1);
      tableRow(row, sc.pid);
      Flight f = fly(sc, std::string(loop.preset) + " with --set pid.table_row=" + row);
      ++runs;
      const AxisMetrics* a = axis(f.summary, loop.axis);
      ours[static_cast<std::size_t>(r)] = a ? a->sse : std::numeric_limits<double>::quiet_NaN();
      const PidGains& g = gainsOf(sc.pid, loop.axis);
      const double thesis = loop.thesis_sse[static_cast<std::size_t>(r)];
      rows.push_back({std::to_string(r + 1), num(g.P), num(g.I), num(g.D), num(g.N), num(thesis),
                      num(ours[static_cast<std::size_t>(r)]),
                      num(sc.sse_interval_s * ours[static_cast<std::size_t>(r)] / thesis, 3)});
      f.log.clear();  // only the description is kept (for the provenance)
      derived.push_back(std::move(f));
    }
    const std::vector<int> rt = ranks(loop.thesis_sse), ro = ranks(ours);
    int agree = 0, improving = 0;
    for (int r = 0; r < 7; ++r) {
      rows[static_cast<std::size_t>(r)].push_back(std::to_string(rt[static_cast<std::size_t>(r)]));
      rows[static_cast<std::size_t>(r)].push_back(std::to_string(ro[static_cast<std::size_t>(r)]));
      if (r > 0) {
        const bool thesis_down = loop.thesis_sse[static_cast<std::size_t>(r)] <
                                 loop.thesis_sse[static_cast<std::size_t>(r - 1)];
        const bool ours_down =
            ours[static_cast<std::size_t>(r)] < ours[static_cast<std::size_t>(r - 1)];
        agree += thesis_down == ours_down ? 1 : 0;
        improving += ours_down ? 1 : 0;
      }
    }
    t.rows = std::move(rows);
    d.table(std::move(t));
    double lo = std::numeric_limits<double>::infinity(), hi = 0;
    for (int r = 0; r < 7; ++r) {
      const double dt =
          0.01 * ours[static_cast<std::size_t>(r)] / loop.thesis_sse[static_cast<std::size_t>(r)];
      lo = std::min(lo, dt);
      hi = std::max(hi, dt);
    }
    const int best =
        static_cast<int>(std::min_element(ours.begin(), ours.end()) - ours.begin()) + 1;
    d.paragraph(
        std::string(loop.name) + ": the thesis's SSE falls from every row to the next; ours " +
        (improving == 6 ? "does too"
                        : "falls on " + std::to_string(improving) + " of the 6 steps") +
        " (the direction of " + std::to_string(agree) + " of 6 steps agrees). Our best row is " +
        std::to_string(best) + (best == 7 ? ", the thesis's choice" : " (the thesis chose row 7)") +
        ". The implied sampling interval ranges from " + num(lo, 3) + " s to " + num(hi, 3) +
        " s (a factor " + num(hi / lo, 3) + ")" +
        (hi > 1.2 * lo
             ? ": not one interval, so the printed SSE cannot be our trajectories sampled "
               "uniformly; the thesis's trajectories differ from ours (its Simulink model's "
               "details, solver settings and sampling are not printed) and only the ordering "
               "of the rows can be compared."
             : ": nearly one interval, consistent with our trajectories summed at about that "
               "interval."));
  }
}

// ---- tuning ----------------------------------------------------------------------------------

/// Chapter 6's second direction, done (docs/model.md §17, §18): the NMPC and its learned model
/// against the E-SSPC, nominal and under mismatch (comparison.h).
void comparisonSection(doc::Document& d, const ReportOptions& o, long& runs) {
  d.heading(2, "Nonlinear MPC and a learned model (Chapter 6: nonlinear modelling in the MPC)");
  if (!o.comparison) {
    d.paragraph(
        "Skipped for this report. With it, two model corrections are learned and the E-SSPC, "
        "the NMPC and the NMPC with the learned model fly the circle, the helix and the "
        "figure-eight, nominal and under mismatch (quadtrack_bench --comparison prints the same "
        "table).");
    return;
  }
  ComparisonOptions co = o.comparison_options;
  co.progress = [&](const std::string& s) { progress(o, s); };
  const Comparison c = nmpcComparison(co);
  runs += static_cast<long>(c.rows.size()) + c.nominal_model.flights + c.mismatch_model.flights;
  d.paragraph(
      "The thesis closes with \"integrate in the MPC scheme nonlinear modeling techniques, e.g. "
      "neural networks\". QuadTrack's NMPC predicts with the full Newton-Euler model of §2 "
      "(RK4, real-time iteration, docs/model.md §17); its learned correction adds the "
      "acceleration the nominal model misses, a linear path plus a tanh network fitted to "
      "flights of the circle and seeded excitation manoeuvres (§18). One correction is learned "
      "per plant from the circle alone, so the helix and the figure-eight show how far it "
      "carries. Mismatch: the simulated vehicle 30 % heavier than the controllers think, drag "
      "0.3 N·s/m per axis, a 1.5 m/s wind. The observers estimate a constant acceleration "
      "(offset-free MPC). Errors are of the last half of each " +
      num(co.duration_s) + " s flight" +
      (co.duration_s != 40 ? std::string(" (shorter than the presets' 40 s for this report)")
                           : std::string()) +
      ".");
  Table t;
  t.caption = "E-SSPC, NMPC and NMPC + learned model";
  t.header = {"reference", "plant", "controller", "RMSE [m]", "max |e| [m]", "effort"};
  if (o.timing) t.header.push_back("sample p50 / p99 [µs]");
  for (const ComparisonRow& r : c.rows) {
    std::vector<std::string> row = {
        r.reference,
        r.plant,
        r.controller + (r.status == "finished" ? "" : " (" + r.status + ")"),
        num(r.rmse_last_half_m, 3),
        num(r.max_error_last_half_m, 3),
        num(r.control_effort, 3)};
    if (o.timing) {
      auto us = [](double v) {
        char b[32];
        std::snprintf(b, sizeof b, v < 10 ? "%.2f" : "%.0f", v);
        return std::string(b);
      };
      row.push_back(us(r.sample_p50_us) + " / " + us(r.sample_p99_us));
    }
    t.rows.push_back(std::move(row));
  }
  d.table(std::move(t));
  const LearnedModelInfo& m = c.mismatch_model;
  d.paragraph("The learned corrections: on the nominal plant the one-step residual is " +
              num(c.nominal_model.nominal_validation_rms, 3) + " m/s² before and " +
              num(c.nominal_model.validation_rms, 3) +
              " after (nothing to learn, and the NMPC's rows are unchanged); under mismatch " +
              num(m.nominal_validation_rms, 3) + " m/s² before, " +
              num(m.linear_validation_rms, 3) + " with the linear path alone and " +
              num(m.validation_rms, 3) + " with the network (validation blocks, " +
              std::to_string(m.train_samples) + " training and " +
              std::to_string(m.validation_samples) + " validation windows of " + num(m.window_s) +
              " s, best epoch " + std::to_string(m.best_epoch) + " of " + std::to_string(m.epochs) +
              ").");
}

void tuningSection(doc::Document& d, const ReportOptions& o, long& runs, double& wall) {
  d.heading(2, "The tuning result (Chapter 6: automatic tuning by particle swarm)");
  if (!o.tuning) {
    d.paragraph(
        "Skipped for this report (--report-tuning off). With it, the particle swarm of "
        "resources/tuning/ is run on each preset it names (about a minute on two cores).");
    return;
  }
  d.paragraph(
      "The thesis tuned by hand on the SSE (5.1); QuadTrack's tuning studio searches the same "
      "gains and weights by particle swarm (Clerc-Kennedy constriction, seeded). Each row starts "
      "from the published values (Table 5.2's last row, the §5.3 weights) with the spec of "
      "resources/tuning/ for that preset." +
      std::string(o.tuning_swarm || o.tuning_iterations
                      ? " This report ran a reduced swarm (" + std::to_string(o.tuning_swarm) +
                            " particles × " + std::to_string(o.tuning_iterations) +
                            " iterations, 0 = as the spec says), so the tuned costs are "
                            "not those of the full study in the README."
                      : ""));
  Table t;
  t.caption = "Particle swarm tuning from the published values";
  t.header = {"scenario", "cost", "start", "tuned", "change", "evaluations", "tuned values"};
  const auto t0 = Clock::now();
  for (const auto& [name, text] : bundledTuningSpecs()) {
    progress(o, "tuning " + name);
    TuneSpec spec = tuneSpecFromJson(text, "resources/tuning/" + name + ".json");
    if (o.tuning_swarm > 0) spec.pso.swarm = o.tuning_swarm;
    if (o.tuning_iterations > 0) spec.pso.iterations = o.tuning_iterations;
    const Scenario base = presetOrThrow(name);
    const TuneResult r = tune(base, spec);
    runs += r.evaluations;
    std::string axes;
    for (const std::string& a : spec.cost.axes)
      axes += (axes.empty() ? "" : " + ") + std::string(symbol(a));
    const double change = r.initial_cost > 0 ? 100.0 * (r.best_cost / r.initial_cost - 1) : 0;
    std::string values;
    for (std::size_t i = 0; i < spec.params.size() && i < r.best_values.size(); ++i)
      values += (i ? ", " : "") + spec.params[i].path + " = " + num(r.best_values[i], 3);
    t.rows.push_back({name, "SSE " + (axes.empty() ? std::string("all axes") : axes),
                      num(r.initial_cost), num(r.best_cost), num(change, 3) + " %",
                      std::to_string(r.evaluations), values});
  }
  wall = std::chrono::duration<double>(Clock::now() - t0).count();
  d.table(std::move(t));
  d.paragraph(
      "SSE (5.1) alone rewards ever more aggressive loops (it carries no price for effort or "
      "saturation): the swarm drives gains to the upper bounds of their search ranges. The "
      "tuning studio offers an RMSE + effort cost for that reason.");
}

// ---- docs/model.md: corrections and choices --------------------------------------------------

std::string stripMarkdown(std::string s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s.compare(i, 2, "**") == 0) {
      ++i;
      continue;
    }
    if (s[i] == '`' || s[i] == '\\') continue;
    out += s[i];
  }
  return out;
}

void correctionsSection(doc::Document& d) {
  d.heading(2, "Corrections and choices (docs/model.md)");
  d.paragraph(
      "Where the printed equations are garbled or the text leaves a choice open, QuadTrack "
      "departs from or completes the thesis; docs/model.md gives each with its reasoning. The "
      "items below are its statements of a misprint, a correction or a choice, section by "
      "section, as compiled into this program.");
  std::istringstream in(modelDocument());
  std::string line, section, item;
  std::vector<std::string> items;
  auto flushItem = [&] {
    if (item.empty()) return;
    const std::string lower = [&] {
      std::string l = item;
      std::transform(l.begin(), l.end(), l.begin(),
                     [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
      return l;
    }();
    bool keep = false;
    for (const char* k : {"(choice)", "printed", "misprint", "corrected", "garbled", "typo"})
      keep = keep || lower.find(k) != std::string::npos;
    if (keep) items.push_back(stripMarkdown(item));
    item.clear();
  };
  auto flushSection = [&] {
    flushItem();
    if (!items.empty() && !section.empty()) {
      d.heading(3, stripMarkdown(section));
      d.list(std::move(items));
    }
    items.clear();
  };
  bool in_code = false;
  while (std::getline(in, line)) {
    if (line.rfind("```", 0) == 0) {
      in_code = !in_code;
      continue;
    }
    if (in_code || line.rfind("    ", 0) == 0) {  // code blocks and indented equations
      flushItem();
      continue;
    }
    if (line.rfind("## ", 0) == 0) {
      flushSection();
      section = line.substr(3);
      continue;
    }
    if (line.rfind("### ", 0) == 0 || line.rfind("# ", 0) == 0 || line.rfind("|", 0) == 0) {
      flushItem();
      continue;
    }
    if (line.empty()) {
      flushItem();
      continue;
    }
    if (line.rfind("- ", 0) == 0) {
      flushItem();
      item = line.substr(2);
      continue;
    }
    const std::size_t lead = line.find_first_not_of(' ');
    item += (item.empty() ? "" : " ") + line.substr(lead == std::string::npos ? 0 : lead);
  }
  flushSection();
}

// ---- provenance ------------------------------------------------------------------------------

void provenance(doc::Document& d, const ReportOptions& o, const std::vector<Flight>& flights,
                const std::vector<Flight>& derived, const std::string& speed) {
  d.heading(2, "Provenance");
  d.list({"Program: quadtrack " + o.version + ", built from commit " +
              (o.commit.empty() ? std::string("unknown") : o.commit) + ".",
          "Generated: " + o.generated + "." + (speed.empty() ? "" : " " + speed),
          "Every run below is deterministic: the same scenario gives the same numbers, in the "
          "window or headless. Re-fly any of them with quadtrack --headless --scenario FILE "
          "(save the JSON below as FILE), or by the command given."});
  for (const Flight& f : flights)
    d.code("Scenario " + f.sc.name + " (" + f.how + "): " + statusText(f), scenarioToJson(f.sc));
  if (!derived.empty()) {
    std::vector<std::string> items;
    for (const Flight& f : derived)
      items.push_back(f.how + ": " + statusText(f));
    d.paragraph(
        "Runs derived from the presets above by one override (their full JSON is the "
        "preset's with that field changed):");
    d.list(std::move(items));
  }
}

std::string speedLine(const ReportOptions& o, double circle_wall_s, double circle_t, double total_s,
                      long runs, double tuning_s) {
  if (!o.timing) return "";
  std::string s = "Speed on this machine: the " + num(circle_t, 3) + " s circle flew in " +
                  num(circle_wall_s * 1e3, 3) + " ms (" +
                  std::to_string(std::lround(circle_t / std::max(circle_wall_s, 1e-9))) +
                  "× real time); the report's " + std::to_string(runs) + " runs took " +
                  num(total_s, 3) + " s";
  if (tuning_s > 0) s += ", of which the tuning " + num(tuning_s, 3) + " s";
  return s + ".";
}

}  // namespace

// ---------------------------------------------------------------------------------------------

Report thesisReport(const ReportOptions& o) {
  const auto t0 = Clock::now();
  Report rep;
  doc::Document& d = rep.document;
  Claims claims;
  std::vector<Flight> flights, derived;
  d.title = "QuadTrack: Chapter 5 of the thesis, regenerated";
  d.subtitle =
      "Trajectory tracking for an unmanned quadrotor using model predictive control — the "
      "simulations of Chapter 5 flown again by QuadTrack " +
      o.version +
      ", their figures, the "
      "chapter's claims checked, and the Table 5.2 study.";

  // §5.1 to §5.3: every flight first (the claims summary goes at the top).
  for (const SectionCase& c : kOpenLoop) {
    progress(o, std::string("§") + c.section + " " + c.preset);
    flights.push_back(fly(presetOrThrow(c.preset), std::string("preset ") + c.preset));
    openLoopClaims(flights.back(), c, claims);
  }
  for (const SectionCase& c : kPid) {
    progress(o, std::string("§") + c.section + " " + c.preset);
    flights.push_back(fly(presetOrThrow(c.preset), std::string("preset ") + c.preset));
    pidClaims(flights.back(), c, claims);
  }
  for (const char* p : {"mpc-setpoint", "mpc-circle", "mpc-helix"}) {
    progress(o, std::string("§5.3 ") + p);
    flights.push_back(fly(presetOrThrow(p), std::string("preset ") + p));
  }
  const Flight& setpoint = flights[9];
  const Flight& circle = flights[10];
  const Flight& helix = flights[11];
  mpcSetpointClaims(setpoint, claims);
  trackingClaims(circle, "5.3.2.1", "5.33–5.39", "circle", claims);
  trackingClaims(helix, "5.3.2.2", "5.40–5.46", "helix", claims);
  rep.runs = static_cast<long>(flights.size());

  // Summary.
  int passed = 0;
  for (const Claim& c : claims.all())
    passed += c.pass ? 1 : 0;
  d.heading(2, "Summary");
  d.paragraph(std::to_string(passed) + " of " + std::to_string(claims.all().size()) +
              " claims of Chapter 5 hold in QuadTrack's simulation (each is listed with its "
              "section below, with how it was checked and what was measured). Every figure of "
              "§5.1 to §5.3 is redrawn from the bundled preset of its section; a figure that "
              "shows two quantities is drawn as two panels. 3D figures are drawn as an "
              "isometric projection with the top view beside it.");
  Table failed;
  failed.caption = "Claims that do not hold";
  failed.header = {"§", "the thesis says", "measured"};
  for (const Claim& c : claims.all())
    if (!c.pass) failed.rows.push_back({c.section, c.statement, c.measured});
  if (!failed.rows.empty()) {
    d.table(std::move(failed));
    d.paragraph(
        "The thesis's words are read literally here; where the physics says otherwise the check "
        "fails and the measured value shows by how much (e.g. an open-loop tilt of more than a "
        "radian cannot keep its altitude: the thrust's vertical part falls with cos φ).");
  }

  // §5.1
  d.heading(1, "5.1 Open loop simulations for the basic movements");
  d.paragraph(
      "The rotor speeds are held constant from rest at the origin (Table 5.1 vehicle); the "
      "integrator is the Dormand-Prince 5(4) pair of ode45. Throttle: all four at 250 rad/s. "
      "Roll: Ω2 = 211, Ω4 = 215 rad/s, Ω1 = Ω3 at hover. Pitch: Ω1 = 210, Ω3 = 216 rad/s. "
      "Yaw: Ω1 = Ω3 = 211, Ω2 = Ω4 = 215 rad/s.");
  for (std::size_t i = 0; i < kOpenLoop.size(); ++i)
    sectionFigures(d, flights[i], kOpenLoop[i], claims);

  // §5.2
  d.heading(1, "5.2 Closed loop simulations using PID controllers");
  d.paragraph(
      "Four PID loops (z, φ, θ, ψ) in Simulink's parallel form P + I/s + D N s/(s + N), sampled "
      "every 1 ms, with Table 5.2's last row; every run starts hovering at z = 1 m.");
  for (std::size_t i = 0; i < kPid.size(); ++i)
    sectionFigures(d, flights[4 + i], kPid[i], claims);
  table52(d, o, derived, rep.runs);

  // §5.3
  d.heading(1, "5.3 Closed loop simulations using MPC");
  d.paragraph(
      "The E-SSPC (hp = hc = 18) controls the position every 0.1 s and hands U1 and the "
      "reference angles to the PD attitude loops (N = 16, KP = 1, KD = 19/19/18), which run "
      "every 1 ms.");
  d.heading(2, "5.3.1 Reaching a certain point in space");
  d.figure(pairFigure(
      setpoint, "Figure 5.29 (left): response of x; Figure 5.30 (right): response of y", "x", "y"));
  d.figure(pairFigure(setpoint, "Figure 5.31: response of z", "z", ""));
  d.figure(spaceFigure(setpoint,
                       "Figure 5.32: response for the task of reaching a certain point in space"));
  {
    Table t = claims.table("5.3.1");
    t.caption = "Claims of §5.3.1";
    d.table(std::move(t));
  }
  for (const auto& [f, sec, title, first_fig, what] :
       {std::tuple{&circle, "5.3.2.1", "Tracking a reference circle trajectory", 33, "circle"},
        std::tuple{&helix, "5.3.2.2", "Tracking a reference spiral (helix) trajectory", 40,
                   "helix"}}) {
    d.heading(2, std::string(sec) + " " + title);
    const std::string a = std::to_string(first_fig), b = std::to_string(first_fig + 1);
    d.figure(pairFigure(
        *f, "Figure 5." + a + " (left): response of x; Figure 5." + b + " (right): response of y",
        "x", "y"));
    d.figure(pairFigure(*f,
                        "Figure 5." + std::to_string(first_fig + 2) +
                            " (left): response of z; Figure 5." + std::to_string(first_fig + 3) +
                            " (right): response of the Euler angle φ",
                        "z", "phi"));
    d.figure(pairFigure(*f,
                        "Figure 5." + std::to_string(first_fig + 4) +
                            " (left): response of the Euler angle θ; Figure 5." +
                            std::to_string(first_fig + 5) +
                            " (right): response of the Euler angle ψ",
                        "theta", "psi"));
    d.figure(spaceFigure(*f, "Figure 5." + std::to_string(first_fig + 6) + ": the " + what +
                                 " trajectory in space"));
    Table t = claims.table(sec);
    t.caption = std::string("Claims of §") + sec;
    d.table(std::move(t));
  }

  d.heading(1, "Beyond the chapter");
  double tuning_s = 0;
  tuningSection(d, o, rep.runs, tuning_s);
  comparisonSection(d, o, rep.runs);
  correctionsSection(d);
  const double total = std::chrono::duration<double>(Clock::now() - t0).count();
  provenance(d, o, flights, derived,
             speedLine(o, circle.wall_s, circle.sc.duration_s, total, rep.runs, tuning_s));
  rep.claims = claims.all();
  return rep;
}

Report scenarioReport(const Scenario& sc, const std::string& source, const ReportOptions& o) {
  if (Issues issues = sc.validate(); !issues.empty()) throw InputError(std::move(issues));
  const auto t0 = Clock::now();
  Report rep;
  doc::Document& d = rep.document;
  d.title = "QuadTrack report: " + sc.name;
  d.subtitle = sc.description.empty() ? source : sc.description + " (" + source + ")";
  progress(o, "flying " + sc.name);
  const Flight f = fly(sc, source);
  rep.runs = 1;

  d.heading(2, "The run");
  d.paragraph("Controller: " + std::string(toString(sc.controller)) + "; duration " +
              num(sc.duration_s) + " s; status: " + statusText(f) +
              " at t = " + num(f.summary.t_end) + " s. " +
              (sc.idealPlant() ? "The plant is the thesis's ideal model."
                               : "The plant differs from the thesis's ideal model (rotor lag, "
                                 "drag, wind or a model mismatch; see the parameters)."));
  Table m;
  m.caption = "Metrics per axis (the axes with a reference)";
  m.header = {"axis",          "RMSE",         "max |e|",           "SSE (5.1)",
              "overshoot [%]", "settling [s]", "steady-state error"};
  for (const AxisMetrics& a : f.summary.axes)
    m.rows.push_back({symbol(a.axis), num(a.rmse), num(a.max_abs_error), num(a.sse),
                      a.overshoot_pct ? num(*a.overshoot_pct, 3) : "–",
                      a.settling_time_s ? num(*a.settling_time_s, 4) : "–",
                      a.steady_state_error ? num(*a.steady_state_error, 3) : "–"});
  if (!m.rows.empty()) d.table(std::move(m));
  Table s;
  s.caption = "Run summary";
  s.header = {"quantity", "value"};
  auto opt = [](const std::optional<double>& v, const char* unit) {
    return v ? num(*v) + " " + unit : std::string("–");
  };
  s.rows = {
      {"RMSE of the position", opt(f.summary.rmse_pos, "m")},
      {"RMSE of the position, last half", opt(f.summary.rmse_pos_last_half, "m")},
      {"time to track (error < 5 cm from then on)", opt(f.summary.time_to_track_s, "s")},
      {"control effort (RMS rotor deviation / hover)", num(f.summary.control_effort)},
      {"MPC samples", std::to_string(f.summary.mpc_steps)},
      {"rotor clamps", std::to_string(f.summary.rotor_clamp_count)},
      {"integrator steps (rejected)", std::to_string(f.summary.integrator_steps) + " (" +
                                          std::to_string(f.summary.integrator_rejected) + ")"}};
  d.table(std::move(s));

  d.heading(2, "Time plots");
  d.figure(pairFigure(f, "Position x and y", "x", "y"));
  d.figure(pairFigure(f, "Height z and yaw ψ", "z", "psi"));
  d.figure(pairFigure(f, "Roll φ and pitch θ", "phi", "theta"));
  d.figure(rotorFigure(f, "Rotor speeds"));
  d.figure(spaceFigure(f, "The flight in space (isometric projection and top view)"));

  if (sc.controller != ControllerType::kOpenLoop) {
    d.heading(2, "Linear analysis at hover");
    try {
      const Analysis a = analyze(sc);
      if (a.has_esspc) {
        Table t;
        t.caption = "E-SSPC closed loops at hover (docs/model.md §15.1)";
        t.header = {"subsystem", "dt [s]", "β", "spectral radius", "stable"};
        for (const EsspcLoopAnalysis* e : {&a.z, &a.xy})
          t.rows.push_back({e->subsystem, num(e->dt_s), num(e->beta), num(e->spectral_radius),
                            e->stable ? "yes" : "no"});
        d.table(std::move(t));
      }
      Table t;
      t.caption = "PID / PD loops at hover (docs/model.md §15.2)";
      t.header = {"loop",
                  "period [s]",
                  "gain margin [dB]",
                  "at [rad/s]",
                  "phase margin [°]",
                  "crossover [rad/s]",
                  "spectral radius",
                  "stable"};
      for (const PidLoopAnalysis& l : a.loops)
        t.rows.push_back({l.name, num(l.period_s),
                          std::isinf(l.gain_margin_db) ? "inf" : num(l.gain_margin_db, 3),
                          num(l.phase_crossover_rad_s, 4), num(l.phase_margin_deg, 3),
                          num(l.crossover_rad_s, 4), num(l.spectral_radius, 6),
                          l.stable ? "yes" : "no"});
      d.table(std::move(t));
    } catch (const InputError& e) {
      d.paragraph("No linear analysis: " + e.issues().front().message());
    }
  }

  d.heading(2, "Parameters");
  Table p;
  p.caption = "Every field of the scenario (docs/parameters.md explains each)";
  p.header = {"field", "value", "unit"};
  for (const ParamSpec& spec : parameterRegistry()) {
    if (!spec.written) continue;
    p.rows.push_back({spec.path, paramText(sc, ParamRef{&spec, -1}), spec.unit});
  }
  d.table(std::move(p));
  const double total = std::chrono::duration<double>(Clock::now() - t0).count();
  std::string speed;
  if (o.timing)
    speed = "Speed on this machine: the run took " + num(f.wall_s * 1e3, 3) + " ms (" +
            std::to_string(std::lround(f.summary.t_end / std::max(f.wall_s, 1e-9))) +
            "× real time); the report " + num(total, 3) + " s.";
  std::vector<Flight> flights;
  flights.push_back(f);
  flights.back().log.clear();
  provenance(d, o, flights, {}, speed);
  return rep;
}

std::string writeReport(const Report& r, const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path folder(dir);
  if (fs::exists(folder, ec) && !fs::is_directory(folder, ec))
    return "is not a folder (the report writes report.html and report.pdf into a folder)";
  fs::create_directories(folder, ec);
  if (ec) return "cannot create the folder: " + ec.message();
  const std::string html = (folder / "report.html").string();
  const std::string pdf = (folder / "report.pdf").string();
  OutputTransaction tx;
  for (const std::string& path : {html, pdf})
    if (std::string why = OutputTransaction::checkWritable(path); !why.empty()) return why;
  if (std::string why = tx.stage(html, doc::toHtml(r.document)); !why.empty()) return why;
  if (std::string why = tx.stage(pdf, doc::toPdf(r.document)); !why.empty()) return why;
  return tx.commit();
}

}  // namespace quadtrack
