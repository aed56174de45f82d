#pragma once
/// \file environment.h
/// The world around the thesis's ideal vehicle (docs/model.md §13): the wind (constant, "1 - cos"
/// gusts, Dryden turbulence) and the sensors between the plant and the controllers (seeded
/// Gaussian noise, a delay). Each part splits like the simulator: the settings built once into
/// a const model (filter matrices, directions), and a small mutable state (filter states,
/// random streams, the delay line) that lives in the run's Context.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <vector>

#include "quadtrack/dynamics.h"
#include "quadtrack/scenario.h"

namespace quadtrack {

/// A seeded pseudo-random stream: xoshiro256** (Blackman & Vigna), seeded through splitmix64
/// from (seed, stream) so that independent streams of one seed never overlap in practice. The
/// sequence is the same on every platform; normal() uses the Marsaglia polar method.
class Rng {
 public:
  Rng(std::uint64_t seed = 1, std::uint64_t stream = 0);
  std::uint64_t next();
  /// Uniform in [0, 1) with 53 random bits.
  double uniform();
  /// Standard normal N(0, 1).
  double normal();
  /// The next 2 * pairs values of normal() into out, in its order: the polar method's
  /// candidate points drawn first, with a rejection taken without a branch, then the accepted
  /// points' logarithms, divisions and roots, independent of each other (they overlap in the
  /// pipeline; normal()'s own rejection branch, mispredicted on one candidate in five, would
  /// throw away the work in flight). pairs <= kMaxPairs.
  static constexpr int kMaxPairs = 32;
  void normalPairs(double* out, int pairs);

 private:
  std::array<std::uint64_t, 4> s_{};
  double spare_ = 0;
  bool has_spare_ = false;
};

/// The normal draws of one Rng, taken a block at a time: next() returns exactly the sequence
/// of rng.normal() called one by one (the draws are only made earlier), but a block's draws,
/// independent of each other but for the generator's cheap state, overlap their logarithm,
/// division and square root in the pipeline instead of each waiting for the last (the sensors
/// draw twelve a controller tick).
class NormalBlock {
 public:
  NormalBlock() = default;
  explicit NormalBlock(const Rng& rng) : rng_(rng) {}
  double next() {
    if (pos_ == kBlock) refill();
    return block_[pos_++];
  }

 private:
  static constexpr int kBlock = 48;  // 24 pairs
  static_assert(kBlock % 2 == 0 && kBlock / 2 <= Rng::kMaxPairs);
  void refill();
  Rng rng_;
  std::array<double, kBlock> block_{};
  int pos_ = kBlock;  // none drawn yet
};

/// One channel of the Dryden turbulence as a continuous linear shaping filter driven by white
/// noise of one-sided unit spectral density (the MIL-HDBK-1797 normalisation), discretised
/// exactly (Van Loan) at the sample time: x_{k+1} = Phi x_k + L_Q n_k, y_k = C x_k, n_k ~ N(0, I).
struct ShapingFilter {
  int n = 0;  ///< 1 (longitudinal) or 2 (lateral, vertical)
  Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
  Eigen::Vector2d B = Eigen::Vector2d::Zero();
  Eigen::RowVector2d C = Eigen::RowVector2d::Zero();
  double q = 0;  ///< white-noise intensity of the continuous input (pi for unit one-sided PSD)
  Eigen::Matrix2d Phi = Eigen::Matrix2d::Zero();
  Eigen::Matrix2d L_Q = Eigen::Matrix2d::Zero();  ///< Cholesky factor of the discrete noise
  Eigen::Matrix2d L_P = Eigen::Matrix2d::Zero();  ///< ... of the stationary covariance
  /// Stationary variance of the output of the continuous filter (C P_c C^T).
  double stationaryVariance() const;
};

/// The low-altitude Dryden model at one altitude, wind speed and airspeed.
struct DrydenModel {
  /// MIL-HDBK-1797 (low altitude, h in ft): L_u = 2 L_v = h / (0.177 + 0.000823 h)^1.2,
  /// 2 L_w = h; sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4.
  DrydenModel(const TurbulenceSettings& s, const Eigen::Vector3d& mean_wind_W);
  double sigma_u = 0, sigma_v = 0, sigma_w = 0;  ///< [m/s]
  double L_u = 0, L_v = 0, L_w = 0;              ///< scale lengths [m] (1797 notation)
  double V = 1;                                  ///< airspeed [m/s]
  ShapingFilter u, v, w;
  /// Unit vectors of the longitudinal (along the horizontal mean wind, else x_W), lateral and
  /// vertical components in the world frame.
  Eigen::Vector3d e_u = Eigen::Vector3d::UnitX(), e_v = Eigen::Vector3d::UnitY(),
                  e_w = Eigen::Vector3d::UnitZ();
};

/// The filter states and the random stream of one run's turbulence.
struct TurbulenceState {
  Eigen::Vector2d xu = Eigen::Vector2d::Zero(), xv = Eigen::Vector2d::Zero(),
                  xw = Eigen::Vector2d::Zero();
  Rng rng;
  Eigen::Vector3d wind_W = Eigen::Vector3d::Zero();  ///< the held sample [m/s]
};

/// The whole wind: constant + gusts(t) + turbulence (held).
class WindField {
 public:
  WindField() = default;
  explicit WindField(const EnvironmentSettings& env);
  bool active() const { return active_; }
  bool turbulent() const { return turbulent_; }
  const DrydenModel* dryden() const { return turbulent_ ? &dryden_ : nullptr; }
  /// Starts a run's turbulence in its stationary distribution (seeded).
  void start(TurbulenceState& st) const;
  /// One turbulence sample period: the filters advance and the held sample is updated.
  void advance(TurbulenceState& st) const;
  /// The deterministic part at time t: constant + the sum of the gusts.
  Eigen::Vector3d steadyAt(double t) const { return constant_ + gustsAt(t); }
  /// The sum of the gusts at time t. Inline, and without a call before the first gust and
  /// after the last (the extended plant asks at every integrator stage).
  Eigen::Vector3d gustsAt(double t) const {
    if (t < gusts_from_s_ || t > gusts_to_s_) return Eigen::Vector3d::Zero();
    return gustsWithin(t);
  }
  const Eigen::Vector3d& constant() const { return constant_; }
  bool hasGusts() const { return !gusts_.empty(); }

 private:
  bool active_ = false, turbulent_ = false;
  Eigen::Vector3d constant_ = Eigen::Vector3d::Zero();
  std::vector<WindGust> gusts_;
  /// Where a gust can be non-zero: t < the first start is before every gust exactly (t - start
  /// < 0), and the end is the latest start + duration with a margin, so that past it every
  /// gust's t - start > duration however it rounds. No gusts: never.
  double gusts_from_s_ = std::numeric_limits<double>::infinity();
  double gusts_to_s_ = -std::numeric_limits<double>::infinity();
  Eigen::Vector3d gustsWithin(double t) const;
  DrydenModel dryden_{TurbulenceSettings{}, Eigen::Vector3d::Zero()};
  std::uint64_t seed_ = 1;
};

/// What the controllers see of a run: a delay line of true states and one random stream per
/// noise group (position, velocity, angles, rates), so that turning one group's noise on or up
/// never changes the noise of another. Allocates only in reset().
class SensorModel {
 public:
  /// Sizes the delay line (delay / Ts controller periods) and seeds the streams.
  void reset(const SensorSettings& s, double Ts, const State& x0);
  /// The measurement at this tick from the true state (noise from the settings in force).
  const State& measure(const SensorSettings& s, const State& x_true);
  const State& last() const { return measured_; }

 private:
  std::vector<State> line_;
  std::size_t head_ = 0;
  long filled_ = 0;
  std::array<NormalBlock, 4> noise_;  // one stream per group
  State measured_ = State::Zero();
};

}  // namespace quadtrack
