#include "quadtrack/learning.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <numbers>
#include <random>

#include "json_reader.h"
#include "quadtrack/nmpc.h"
#include "quadtrack/simulation.h"
#include "quadtrack/work_pool.h"

namespace quadtrack {

namespace {
/// Uniform in [0, 1) from the raw words of mt19937_64 (the standard fixes those, not the
/// library's distributions): the same flights and splits everywhere.
double uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}
double uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * uniform01(rng);
}
/// Fisher-Yates with the raw words.
void shuffle(std::vector<int>& v, std::mt19937_64& rng) {
  for (std::size_t i = v.size(); i > 1; --i)
    std::swap(v[i - 1], v[static_cast<std::size_t>(rng() % i)]);
}
double seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

Issues LearnSpec::validate(const Scenario& sc) const {
  Checker c("");
  if (hidden.empty() || static_cast<int>(hidden.size()) > kMaxHiddenLayers)
    c.fail("hidden", std::to_string(hidden.size()) + " layers",
           "must list 1 to " + std::to_string(kMaxHiddenLayers) + " hidden widths, e.g. [32, 32]");
  for (std::size_t i = 0; i < hidden.size(); ++i)
    if (hidden[i] < 1 || hidden[i] > kMaxHiddenWidth)
      c.fail("hidden[" + std::to_string(i) + "]", std::to_string(hidden[i]),
             "must be an integer in [1, " + std::to_string(kMaxHiddenWidth) + "]");
  if (excitation_flights < 0 || excitation_flights > 200)
    c.fail("excitation_flights", std::to_string(excitation_flights),
           "must be an integer in [0, 200]");
  c.inRange("flight_duration", flight_duration_s, 1, 3600, "s");
  const double Ts = sc.controllerPeriod();
  const double window = window_s > 0 ? window_s : sc.nmpc.dt_s;
  if (!std::isfinite(window_s) || window_s < 0 || window_s > 10) {
    c.fail("window", formatNumber(window_s), "must be 0 (nmpc.dt) or within (0, 10] s");
  } else if (std::abs(window / Ts - std::round(window / Ts)) > 1e-9 * (window / Ts) ||
             std::round(window / Ts) < 1) {
    c.fail("window", formatNumber(window),
           "must be a multiple of the controller period " + formatNumber(Ts) + " s");
  } else if (window > flight_duration_s / 2) {
    c.fail("window", formatNumber(window), "must be at most half the flight duration");
  }
  if (!std::isfinite(stride_s) || stride_s <= 0 || stride_s > 10)
    c.fail("stride", formatNumber(stride_s), "must be within (0, 10] s");
  else if (stride_s < Ts * (1 - 1e-9))
    c.fail("stride", formatNumber(stride_s),
           "must be at least the controller period " + formatNumber(Ts) + " s");
  c.inRange("validation_fraction", validation_fraction, 0.05, 0.5);
  c.inRange("block", block_s, 0.1, 3600, "s");
  if (max_epochs < 1 || max_epochs > 100000)
    c.fail("max_epochs", std::to_string(max_epochs), "must be an integer in [1, 100000]");
  if (batch < 1 || batch > 65536)
    c.fail("batch", std::to_string(batch), "must be an integer in [1, 65536]");
  c.inRange("learning_rate", learning_rate, 1e-6, 1);
  if (patience < 1 || patience > 100000)
    c.fail("patience", std::to_string(patience), "must be an integer in [1, 100000]");
  if (!c.issues().empty()) return c.take();
  // The flights must fly: a controller that tracks and samples that fit in memory.
  if (sc.controller == ControllerType::kOpenLoop)
    c.fail("controller", "open_loop",
           "cannot gather flight data (open loop tumbles); use pid, mpc or nmpc");
  const double samples = (1 + excitation_flights) * flight_duration_s / std::max(stride_s, Ts);
  if (samples > 5e6)
    c.fail("stride", formatNumber(stride_s),
           "gives " + formatDisplay(samples, 3) +
               " windows: at most 5e6 (a longer stride, fewer or shorter flights)");
  return c.take();
}

LearnSpec learnSpecFromJson(const std::string& text, const std::string& source) {
  using detail::json;
  const json j = detail::parseJsonText(text, source);
  LearnSpec s;
  Issues issues;
  {
    detail::Reader r(&j, "", issues);
    int seed = static_cast<int>(s.seed);
    r.integer("seed", seed);
    if (seed < 0) issues.push_back({"seed", std::to_string(seed), "must be an integer >= 0"});
    s.seed = static_cast<std::uint64_t>(std::max(seed, 0));
    if (const json* h = r.get("hidden")) {
      if (!h->is_array()) {
        issues.push_back(
            {"hidden", detail::describe(*h), "must be an array of widths, e.g. [32, 32]"});
      } else {
        s.hidden.clear();
        for (std::size_t i = 0; i < h->size(); ++i) {
          const json& v = (*h)[i];
          if (!v.is_number_integer() || std::abs(v.get<double>()) > 1e6) {
            issues.push_back(
                {"hidden[" + std::to_string(i) + "]", detail::describe(v),
                 "must be an integer in [1, " + std::to_string(kMaxHiddenWidth) + "]"});
            s.hidden.push_back(1);
          } else {
            s.hidden.push_back(v.get<int>());
          }
        }
      }
    }
    r.integer("excitation_flights", s.excitation_flights);
    r.number("flight_duration", s.flight_duration_s);
    r.number("window", s.window_s);
    r.number("stride", s.stride_s);
    r.number("validation_fraction", s.validation_fraction);
    r.number("block", s.block_s);
    r.integer("max_epochs", s.max_epochs);
    r.integer("batch", s.batch);
    r.number("learning_rate", s.learning_rate);
    r.integer("patience", s.patience);
  }
  if (!issues.empty()) throw InputError(std::move(issues));
  return s;
}

std::vector<Scenario> learningFlights(const Scenario& sc, const LearnSpec& spec) {
  std::vector<Scenario> flights;
  Scenario base = sc;
  base.duration_s = spec.flight_duration_s;
  base.log_interval_s = base.sse_interval_s = sc.controllerPeriod();
  flights.push_back(base);
  // Excitation: a seeded mix of circles, figure-eights and helices, faster and wider than the
  // thesis's, at random heights and headings, so that the data cover the velocities, tilts
  // and thrusts a tracking flight meets (and more).
  std::mt19937_64 rng(spec.seed ^ 0x9e3779b97f4a7c15ull);
  for (int i = 0; i < spec.excitation_flights; ++i) {
    Scenario f = base;
    f.name = sc.name + "-excitation-" + std::to_string(i + 1);
    ReferenceSettings& r = f.reference;
    r.heading = HeadingMode::kFixed;
    const double yaw = uniform(rng, -std::numbers::pi, std::numbers::pi);
    switch (i % 3) {
      case 0:
        r.type = ReferenceType::kCircle;
        r.circle.center_m = Eigen::Vector2d(uniform(rng, -1, 1), uniform(rng, -1, 1));
        r.circle.radius_m = uniform(rng, 0.5, 2.5);
        r.circle.period_s = uniform(rng, 5, 20);
        r.circle.z_mean_m = uniform(rng, 2, 4);
        r.circle.z_amplitude_m = uniform(rng, 0, 1.5);
        r.circle.yaw_rad = yaw;
        break;
      case 1:
        r.type = ReferenceType::kFigure8;
        r.figure8.center_m = Eigen::Vector2d(uniform(rng, -1, 1), uniform(rng, -1, 1));
        r.figure8.amplitude_x_m = uniform(rng, 1, 3);
        r.figure8.amplitude_y_m = uniform(rng, 0.5, 2);
        r.figure8.period_s = uniform(rng, 8, 24);
        r.figure8.z_m = uniform(rng, 1, 4);
        r.figure8.yaw_rad = yaw;
        break;
      default:
        r.type = ReferenceType::kHelix;
        r.helix.center_m = Eigen::Vector2d(uniform(rng, -1, 1), uniform(rng, -1, 1));
        r.helix.radius_m = uniform(rng, 0.5, 2);
        r.helix.period_s = uniform(rng, 5, 15);
        r.helix.z_start_m = uniform(rng, 1, 2);
        r.helix.climb_rate_mps = uniform(rng, -0.02, 0.2);
        r.helix.yaw_rad = yaw;
        break;
    }
    flights.push_back(std::move(f));
  }
  return flights;
}

namespace {
/// Keeps what the controllers saw and the commanded rotor speeds at every tick.
struct FlightRecorder : SampleSink {
  std::vector<State> x;
  std::vector<Vec4> omega_cmd;
  void logged(const Sample& s) override {
    x.push_back(s.meas);
    omega_cmd.push_back(s.omega_cmd);
  }
  void metric(const Sample&) override {}
};

struct FlightWindows {
  std::vector<LearnedFeatures> f;
  std::vector<Eigen::Vector3d> y;
  std::vector<int> block;
};

/// The windows of one flight: for each start k, the velocity the nominal model predicts after
/// m ticks (each tick's held command) against the measured one.
FlightWindows windowsOf(const FlightRecorder& rec, const NmpcModel& nominal, double Ts, long m,
                        long stride, double block_s) {
  FlightWindows w;
  const long n = static_cast<long>(rec.x.size());
  const double wh2 = nominal.hoverSquared();
  for (long k = 0; k + m < n; k += stride) {
    State xp = rec.x[static_cast<std::size_t>(k)];
    Vec4 u_mean = Vec4::Zero();
    for (long j = k; j < k + m; ++j) {
      const Vec4 u = rec.omega_cmd[static_cast<std::size_t>(j)].cwiseAbs2() / wh2;
      xp = nominal.step(xp, u, Ts, 1);
      u_mean += u;
    }
    u_mean /= static_cast<double>(m);
    const State& x0 = rec.x[static_cast<std::size_t>(k)];
    const State& x1 = rec.x[static_cast<std::size_t>(k + m)];
    const Eigen::Vector3d dv(x1[ix::vx] - xp[ix::vx], x1[ix::vy] - xp[ix::vy],
                             x1[ix::vz] - xp[ix::vz]);
    if (!x0.allFinite() || !x1.allFinite() || !dv.allFinite()) break;
    // The mean over the window is the residual at its middle to second order in its length:
    // the inputs are taken there (the state) and over it (the mean command).
    w.f.push_back(learnedFeatures(rec.x[static_cast<std::size_t>(k + m / 2)], u_mean));
    w.y.push_back(dv / (static_cast<double>(m) * Ts));
    w.block.push_back(static_cast<int>(std::floor(static_cast<double>(k) * Ts / block_s)));
  }
  return w;
}
}  // namespace

LearnData collectLearningData(const std::vector<Scenario>& flights, const Scenario& sc,
                              const LearnSpec& spec, const std::function<void(int, int)>& progress,
                              const std::atomic<bool>* stop) {
  LearnData d;
  d.Ts = sc.controllerPeriod();
  d.window_s = spec.window_s > 0 ? spec.window_s : sc.nmpc.dt_s;
  const long m = std::max(1L, std::lround(d.window_s / d.Ts));
  const long stride = std::max(1L, std::lround(spec.stride_s / d.Ts));
  const NmpcModel nominal(sc.vehicle);
  const int n = static_cast<int>(flights.size());
  std::vector<FlightWindows> out(static_cast<std::size_t>(n));
  std::atomic<int> done{0};
  std::mutex progress_mutex;
  WorkPool::shared().run(n, [&](int i, int) {
    if (stop && stop->load()) return;
    FlightRecorder rec;
    rec.x.reserve(static_cast<std::size_t>(flights[static_cast<std::size_t>(i)].duration_s / d.Ts) +
                  2);
    rec.omega_cmd.reserve(rec.x.capacity());
    try {
      Simulation sim(flights[static_cast<std::size_t>(i)], &rec);
      while (sim.advance(1000) == RunStatus::kRunning)
        if (stop && stop->load()) return;
    } catch (const std::exception&) {
      // An invalid flight gives no data (the scenario itself was validated before).
    }
    out[static_cast<std::size_t>(i)] = windowsOf(rec, nominal, d.Ts, m, stride, spec.block_s);
    const int k = ++done;
    if (progress) {
      std::lock_guard<std::mutex> lock(progress_mutex);
      progress(k, n);
    }
  });
  long total = 0;
  for (const FlightWindows& w : out)
    total += static_cast<long>(w.f.size());
  d.X.resize(kLearnedInputs, total);
  d.Y.resize(3, total);
  d.flights = n;
  long col = 0;
  int block_base = 0;
  for (int i = 0; i < n; ++i) {
    const FlightWindows& w = out[static_cast<std::size_t>(i)];
    int max_block = -1;
    for (std::size_t j = 0; j < w.f.size(); ++j, ++col) {
      d.X.col(col) = w.f[j];
      d.Y.col(col) = w.y[j];
      d.flight.push_back(i);
      d.block.push_back(block_base + w.block[j]);
      max_block = std::max(max_block, w.block[j]);
    }
    block_base += max_block + 1;
  }
  d.blocks = block_base;
  return d;
}

double predictionRms(const LearnData& d, const LearnedModel* model) {
  if (d.X.cols() == 0) return 0;
  const Eigen::MatrixXd e = model ? Eigen::MatrixXd(d.Y - model->residuals(d.X)) : d.Y;
  return std::sqrt(e.squaredNorm() / static_cast<double>(d.X.cols()));
}

namespace {
/// The columns `idx` of M.
Eigen::MatrixXd columns(const Eigen::MatrixXd& M, const std::vector<int>& idx, std::size_t from,
                        std::size_t to) {
  Eigen::MatrixXd out(M.rows(), static_cast<Eigen::Index>(to - from));
  for (std::size_t j = from; j < to; ++j)
    out.col(static_cast<Eigen::Index>(j - from)) = M.col(idx[j]);
  return out;
}
}  // namespace

LearnResult fitLearnedModel(const LearnData& data, const Scenario& sc, const LearnSpec& spec,
                            const std::function<void(const LearnEpoch&)>& epoch_done,
                            const std::atomic<bool>* stop) {
  const auto t0 = std::chrono::steady_clock::now();
  LearnResult res;
  // Split by blocks (neighbouring windows overlap; whole blocks keep them on one side).
  std::mt19937_64 rng(spec.seed);
  std::vector<int> blocks(static_cast<std::size_t>(data.blocks));
  for (int b = 0; b < data.blocks; ++b)
    blocks[static_cast<std::size_t>(b)] = b;
  shuffle(blocks, rng);
  const int n_val_blocks =
      std::clamp(static_cast<int>(std::lround(spec.validation_fraction * data.blocks)), 1,
                 std::max(1, data.blocks - 1));
  std::vector<char> is_val(static_cast<std::size_t>(data.blocks), 0);
  for (int b = 0; b < n_val_blocks; ++b)
    is_val[static_cast<std::size_t>(blocks[static_cast<std::size_t>(b)])] = 1;
  std::vector<int> train, val;
  for (Eigen::Index j = 0; j < data.X.cols(); ++j)
    (is_val[static_cast<std::size_t>(data.block[static_cast<std::size_t>(j)])] ? val : train)
        .push_back(static_cast<int>(j));
  if (train.size() < 10 || val.empty())
    throw InputError({{"--learn", std::to_string(data.X.cols()) + " windows",
                       "too little flight data to learn from (the flights diverged or are too "
                       "short): at least 10 training windows and one validation window"}});
  const Eigen::MatrixXd Xt = columns(data.X, train, 0, train.size());
  const Eigen::MatrixXd Yt = columns(data.Y, train, 0, train.size());
  const Eigen::MatrixXd Xv = columns(data.X, val, 0, val.size());
  const Eigen::MatrixXd Yv = columns(data.Y, val, 0, val.size());

  // Standardise with the training data's mean and deviation (a constant input keeps scale 1).
  LearnedModel& m = res.model;
  auto standardise = [](const Eigen::MatrixXd& M, auto& mean, auto& sd) {
    mean = M.rowwise().mean();
    const Eigen::MatrixXd c = M.colwise() - Eigen::VectorXd(mean);
    for (Eigen::Index i = 0; i < M.rows(); ++i) {
      const double s = std::sqrt(c.row(i).squaredNorm() / static_cast<double>(M.cols()));
      sd[i] = s > 1e-9 * std::max(1.0, std::abs(mean[i])) ? s : 1.0;
    }
  };
  standardise(Xt, m.in_mean, m.in_std);
  m.out_mean = Yt.rowwise().mean();
  auto normX = [&](const Eigen::MatrixXd& X) -> Eigen::MatrixXd {
    return (X.colwise() - Eigen::VectorXd(m.in_mean)).array().colwise() / m.in_std.array();
  };
  const Eigen::MatrixXd Zt = normX(Xt), Zv = normX(Xv);
  const Eigen::MatrixXd Yct = Yt.colwise() - m.out_mean, Ycv = Yv.colwise() - m.out_mean;
  // The linear path: least squares of the centred targets on the standardised inputs (a tiny
  // ridge keeps a constant or collinear input harmless).
  {
    Eigen::MatrixXd G = Zt * Zt.transpose();
    G.diagonal().array() += 1e-9 * static_cast<double>(Zt.cols());
    m.linear = G.ldlt().solve(Zt * Yct.transpose()).transpose();
  }
  // The network learns what the linear path leaves, in units of its spread per axis.
  const Eigen::MatrixXd Rt = Yct - m.linear * Zt, Rv = Ycv - m.linear * Zv;
  for (int i = 0; i < 3; ++i)
    m.net_scale[i] =
        std::max(1e-6, std::sqrt(Rt.row(i).squaredNorm() / static_cast<double>(Rt.cols())));
  const Eigen::MatrixXd Tt = Rt.array().colwise() / m.net_scale.array();
  const Eigen::MatrixXd Tv = Rv.array().colwise() / m.net_scale.array();
  // RMS of the acceleration-error vector [m/s^2] of network outputs P against targets T.
  auto rms = [&](const Eigen::MatrixXd& P, const Eigen::MatrixXd& T) {
    const Eigen::MatrixXd e = (P - T).array().colwise() * m.net_scale.array();
    return std::sqrt(e.squaredNorm() / static_cast<double>(T.cols()));
  };

  std::vector<int> sizes{kLearnedInputs};
  sizes.insert(sizes.end(), spec.hidden.begin(), spec.hidden.end());
  sizes.push_back(kLearnedOutputs);
  Mlp net(sizes, spec.seed);
  net.W.back().setZero();  // starts as the linear path alone (epoch 0)
  Mlp best = net;
  // Adam (Kingma & Ba 2015) with its usual constants.
  const double b1 = 0.9, b2 = 0.999, eps = 1e-8;
  std::vector<Eigen::MatrixXd> mW, vW, dW;
  std::vector<Eigen::VectorXd> mb, vb, db;
  for (std::size_t l = 0; l < net.W.size(); ++l) {
    mW.push_back(Eigen::MatrixXd::Zero(net.W[l].rows(), net.W[l].cols()));
    vW.push_back(mW.back());
    mb.push_back(Eigen::VectorXd::Zero(net.b[l].size()));
    vb.push_back(mb.back());
  }
  long step = 0;
  double best_val = rms(net.forward(Zv), Tv);
  int best_epoch = 0;
  m.info.linear_validation_rms = best_val;
  std::vector<int> order(train.size());
  for (std::size_t i = 0; i < order.size(); ++i)
    order[i] = static_cast<int>(i);
  res.status = LearnStatus::kFinished;
  for (int epoch = 1; epoch <= spec.max_epochs; ++epoch) {
    if (stop && stop->load()) {
      res.status = LearnStatus::kCancelled;
      break;
    }
    shuffle(order, rng);
    for (std::size_t from = 0; from < order.size(); from += static_cast<std::size_t>(spec.batch)) {
      const std::size_t to = std::min(order.size(), from + static_cast<std::size_t>(spec.batch));
      const Eigen::MatrixXd Xb = columns(Zt, order, from, to), Yb = columns(Tt, order, from, to);
      net.lossAndGradient(Xb, Yb, dW, db);
      ++step;
      const double c1 = 1 - std::pow(b1, static_cast<double>(step));
      const double c2 = 1 - std::pow(b2, static_cast<double>(step));
      const double lr = spec.learning_rate * std::sqrt(c2) / c1;
      for (std::size_t l = 0; l < net.W.size(); ++l) {
        mW[l] = b1 * mW[l] + (1 - b1) * dW[l];
        vW[l] = b2 * vW[l] + (1 - b2) * dW[l].cwiseAbs2();
        net.W[l].array() -= lr * mW[l].array() / (vW[l].array().sqrt() + eps);
        mb[l] = b1 * mb[l] + (1 - b1) * db[l];
        vb[l] = b2 * vb[l] + (1 - b2) * db[l].cwiseAbs2();
        net.b[l].array() -= lr * mb[l].array() / (vb[l].array().sqrt() + eps);
      }
    }
    LearnEpoch e;
    e.epoch = epoch;
    e.train_rms = rms(net.forward(Zt), Tt);
    e.validation_rms = rms(net.forward(Zv), Tv);
    if (!std::isfinite(e.validation_rms)) break;  // diverged: keep the best so far
    if (e.validation_rms < best_val) {
      best_val = e.validation_rms;
      best_epoch = epoch;
      best = net;
      e.best = true;
    }
    res.epochs.push_back(e);
    if (epoch_done) epoch_done(e);
    if (epoch - best_epoch >= spec.patience) {
      res.status = LearnStatus::kStopped;
      break;
    }
  }
  m.net = best;
  m.nominal_mass_kg = sc.vehicle.mass_kg;
  m.nominal_hover_radps = sc.vehicle.hoverSpeed();
  LearnedModelInfo& info = m.info;
  info.scenario = sc.name;
  info.seed = spec.seed;
  info.flights = data.flights;
  info.train_samples = static_cast<long>(train.size());
  info.validation_samples = static_cast<long>(val.size());
  info.epochs = static_cast<int>(res.epochs.size());
  info.best_epoch = best_epoch;
  info.window_s = data.window_s;
  info.train_rms = rms(best.forward(Zt), Tt);
  info.validation_rms = rms(best.forward(Zv), Tv);
  info.nominal_validation_rms = std::sqrt(Yv.squaredNorm() / static_cast<double>(Yv.cols()));
  for (const LearnEpoch& e : res.epochs) {
    info.train_curve.push_back(e.train_rms);
    info.validation_curve.push_back(e.validation_rms);
  }
  res.seconds_training = seconds(t0);
  return res;
}

LearnResult learnModel(const Scenario& sc, const LearnSpec& spec,
                       const std::function<void(const std::string&, int, int)>& progress,
                       const std::function<void(const LearnEpoch&)>& epoch_done,
                       const std::atomic<bool>* stop) {
  if (Issues issues = spec.validate(sc); !issues.empty()) throw InputError(std::move(issues));
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<Scenario> flights = learningFlights(sc, spec);
  const LearnData data = collectLearningData(
      flights, sc, spec,
      [&](int done, int total) {
        if (progress) progress("flying", done, total);
      },
      stop);
  const double flying = seconds(t0);
  if (stop && stop->load()) {
    LearnResult r;
    r.status = LearnStatus::kCancelled;
    r.seconds_flying = flying;
    return r;
  }
  if (progress) progress("training", 0, spec.max_epochs);
  LearnResult r = fitLearnedModel(
      data, sc, spec,
      [&](const LearnEpoch& e) {
        if (progress) progress("training", e.epoch, spec.max_epochs);
        if (epoch_done) epoch_done(e);
      },
      stop);
  r.seconds_flying = flying;
  return r;
}

}  // namespace quadtrack
