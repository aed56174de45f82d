#pragma once
/// \file learned_model.h
/// A learned correction of the NMPC's prediction model (docs/model.md §18), the second half of
/// the thesis's "future work" (Chapter 6: "nonlinear modeling techniques, e.g. neural
/// networks"): a small multilayer perceptron maps what the controller knows at an instant (the
/// state and its normalised squared rotor speeds) to the world-frame acceleration that the
/// nominal model (2.22) misses: a heavier vehicle, drag, a steady wind, rotor lag.
///
///   z = (f(x, u) - in_mean) ./ in_std,   a_residual = out_mean + L z + net_scale .* mlp(z)
///
/// A linear path L (least squares on the training data) carries what is linear in the inputs
/// (a mass error is linear in the thrust vector, a linear drag in the velocity through the air);
/// the network, trained on what L leaves and started from zero output, adds what is not (rotor
/// lag, the couplings of a manoeuvre). The network: tanh hidden layers, a linear output layer. It
/// is QuadTrack's own (Eigen only): a network of ~2 000 weights is evaluated ~160 times per NMPC
/// sample with its input Jacobian, which a small fixed-storage Eigen kernel does in microseconds
/// without allocation, and the learned file must be bit-reproducible from a seed (docs/model.md
/// §18.4 says why not libtorch or dlib).

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "quadtrack/dynamics.h"
#include "quadtrack/validation.h"
#include "quadtrack/vehicle.h"

namespace quadtrack {

/// The network's inputs f(x, u), from the state and the normalised squared rotor speeds u
/// (u_i = W_i^2 / W_H^2 of the controller's vehicle, hover = 1):
///   0-2   v_W = (x', y', z') [m/s]         (drag and wind act on the velocity through the air)
///   3-5   z_B = R_WB e3, the thrust axis    (no angle wraps, unlike psi)
///   6-8   ubar z_B, ubar = mean of u        (the thrust along its axis: (2.22) is this product,
///                                            so a mass error is linear in these three)
///   9-11  (phi', theta', psi') [rad/s]
///   12-15 u1..u4
inline constexpr int kLearnedInputs = 16;
/// The outputs: the residual acceleration (a_x, a_y, a_z) in the world frame [m/s^2].
inline constexpr int kLearnedOutputs = 3;
/// Largest hidden width and number of hidden layers a model file may have (keeps an NMPC sample
/// bounded and lets the evaluation run on the stack).
inline constexpr int kMaxHiddenWidth = 128;
inline constexpr int kMaxHiddenLayers = 4;

using LearnedFeatures = Eigen::Matrix<double, kLearnedInputs, 1>;
using FeatureJacobianX = Eigen::Matrix<double, kLearnedInputs, 12>;
using FeatureJacobianU = Eigen::Matrix<double, kLearnedInputs, 4>;

/// f(x, u), and with Fx, Fu its Jacobians d f / d x and d f / d u.
LearnedFeatures learnedFeatures(const State& x, const Vec4& u, FeatureJacobianX* Fx = nullptr,
                                FeatureJacobianU* Fu = nullptr);
/// Names of the 16 inputs, as in the model file.
const std::vector<std::string>& learnedFeatureNames();

/// A dense network on standardised data: layer l maps a_{l-1} to W_l a_{l-1} + b_l, tanh on
/// every layer but the last.
struct Mlp {
  std::vector<Eigen::MatrixXd> W;
  std::vector<Eigen::VectorXd> b;

  Mlp() = default;
  /// sizes = (inputs, hidden..., outputs); weights Glorot-uniform from `seed`, biases 0.
  Mlp(const std::vector<int>& sizes, std::uint64_t seed);
  int inputs() const { return W.empty() ? 0 : static_cast<int>(W.front().cols()); }
  int outputs() const { return W.empty() ? 0 : static_cast<int>(W.back().rows()); }
  std::vector<int> sizes() const;
  long parameterCount() const;
  /// Outputs of a batch (one column per input).
  Eigen::MatrixXd forward(const Eigen::MatrixXd& X) const;
  /// Half the mean squared error over the batch's entries, 1/(2 n m) sum |Y_hat - Y|^2, and
  /// its gradient with respect to every weight and bias (back-propagation).
  double lossAndGradient(const Eigen::MatrixXd& X, const Eigen::MatrixXd& Y,
                         std::vector<Eigen::MatrixXd>& dW, std::vector<Eigen::VectorXd>& db) const;
};

/// What a model file records about how it was learned (shown by the window and the CLI).
struct LearnedModelInfo {
  std::string scenario;  ///< the scenario the data were flown from
  std::uint64_t seed = 0;
  int flights = 0;
  long train_samples = 0, validation_samples = 0;
  int epochs = 0, best_epoch = 0;
  double window_s = 0;                ///< the interval the targets average over [s]
  double train_rms = 0;               ///< residual left on the training data [m/s^2]
  double validation_rms = 0;          ///< ... on the validation data, at the best epoch
  double linear_validation_rms = 0;   ///< ... with the linear path alone (epoch 0)
  double nominal_validation_rms = 0;  ///< the nominal model's residual on the validation data
  std::vector<double> train_curve;    ///< train RMS per epoch [m/s^2]
  std::vector<double> validation_curve;
};

/// The network with its normalisation and the nominal vehicle it corrects.
class LearnedModel {
 public:
  static constexpr const char* kFormat = "quadtrack-learned-model";
  static constexpr int kVersion = 1;

  Mlp net;
  LearnedFeatures in_mean = LearnedFeatures::Zero(), in_std = LearnedFeatures::Ones();
  Eigen::Vector3d out_mean = Eigen::Vector3d::Zero();
  /// The linear path [m/s^2 per standardised input].
  Eigen::Matrix<double, 3, kLearnedInputs> linear =
      Eigen::Matrix<double, 3, kLearnedInputs>::Zero();
  /// The network's output scale [m/s^2] (the spread of what the linear path leaves).
  Eigen::Vector3d net_scale = Eigen::Vector3d::Ones();
  /// The controller's vehicle the residual was learned against: its mass and hover speed
  /// (which also scales u). Another vehicle needs another model.
  double nominal_mass_kg = 0, nominal_hover_radps = 0;
  LearnedModelInfo info;

  /// The residual acceleration [m/s^2] at (x, u), with its Jacobians d/dx (3 x 12) and d/du.
  /// The layers are evaluated in fixed-capacity storage on the stack.
  Eigen::Vector3d residual(const State& x, const Vec4& u,
                           Eigen::Matrix<double, 3, 12>* Jx = nullptr,
                           Eigen::Matrix<double, 3, 4>* Ju = nullptr) const;
  /// The residuals of a batch of inputs (16 x n, one column each) [m/s^2].
  Eigen::MatrixXd residuals(const Eigen::MatrixXd& F) const;
  /// The model file (JSON, every number round-trip exact).
  std::string toJson() const;
  /// Parses and checks a model file; throws InputError naming each bad field, prefixed by
  /// `field` (e.g. "nmpc.learned_model").
  static LearnedModel fromJson(const std::string& text, const std::string& source,
                               const std::string& field = "model");
  /// Problems of using it with the controller's vehicle `v` (a different mass or hover speed).
  Issues compatibility(const VehicleParams& v, const std::string& field,
                       const std::string& value) const;
  /// 64-bit FNV-1a of the file text it was read from (16 hex digits; "" when built in memory):
  /// the run summary names the exact model a run flew with.
  std::string digest;
};

/// FNV-1a of a text, as 16 hex digits.
std::string fnv1aHex(const std::string& text);

}  // namespace quadtrack
