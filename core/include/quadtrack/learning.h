#pragma once
/// \file learning.h
/// Learning the NMPC's model correction from flight data (docs/model.md §18): `quadtrack
/// --learn` flies a scenario and seeded excitation manoeuvres on the simulated vehicle (which
/// may differ from the controller's: plant.*, drag, wind), turns the flights into targets (the
/// acceleration the nominal model misses over short windows), and fits the MLP of
/// learned_model.h with a train/validation split and early stopping. Deterministic: a seed gives
/// the same file, on any thread count.

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "quadtrack/learned_model.h"
#include "quadtrack/scenario.h"

namespace quadtrack {

/// How to learn (the --spec file; every field optional).
struct LearnSpec {
  std::uint64_t seed = 1;
  std::vector<int> hidden{32, 32};  ///< hidden layer widths, 1..4 layers of 1..128
  /// Flights: the scenario itself, then this many seeded excitation manoeuvres (circles,
  /// figure-eights and helices of random size, speed, height and heading), each this long.
  int excitation_flights = 8;
  double flight_duration_s = 30;
  /// A target is the mean residual acceleration over one window; 0 = the NMPC's interval
  /// (nmpc.dt). Windows start every `stride` seconds.
  double window_s = 0;
  double stride_s = 0.01;
  double validation_fraction = 0.2;  ///< share of the 2 s blocks held out for validation
  double block_s = 2;
  int max_epochs = 400;
  int batch = 128;
  double learning_rate = 2e-3;  ///< Adam's step
  int patience = 30;            ///< epochs without a better validation loss before stopping
  /// Problems of the fields, with `sc` (the scenario to fly) for the window's grid.
  Issues validate(const Scenario& sc) const;
};

/// Parses a --spec file; throws InputError naming each bad field.
LearnSpec learnSpecFromJson(const std::string& text, const std::string& source);

/// The data: one column per window, inputs f(x, u) (learned_model.h) and targets [m/s^2].
struct LearnData {
  Eigen::MatrixXd X;        ///< 16 x n
  Eigen::MatrixXd Y;        ///< 3 x n
  std::vector<int> flight;  ///< the flight of each column
  std::vector<int> block;   ///< its 2 s block, numbered over all flights
  int flights = 0;
  int blocks = 0;
  double window_s = 0;
  double Ts = 0;
};

/// The scenarios of the flights: sc itself, then spec.excitation_flights manoeuvres.
std::vector<Scenario> learningFlights(const Scenario& sc, const LearnSpec& spec);

/// Flies `flights` (in parallel on the work pool; the result does not depend on it) and builds
/// the windows. `progress(done, total)` after each flight; `stop` cancels (returns early).
LearnData collectLearningData(const std::vector<Scenario>& flights, const Scenario& sc,
                              const LearnSpec& spec,
                              const std::function<void(int, int)>& progress = {},
                              const std::atomic<bool>* stop = nullptr);

/// The one-step prediction error of the NMPC's model on the data: the RMS [m/s^2] of the
/// targets left after the model's correction (the nominal model alone with `model` null).
double predictionRms(const LearnData& d, const LearnedModel* model);

struct LearnEpoch {
  int epoch = 0;                             ///< 1-based
  double train_rms = 0, validation_rms = 0;  ///< [m/s^2]
  bool best = false;
};

enum class LearnStatus { kFinished, kStopped, kCancelled };

struct LearnResult {
  LearnStatus status = LearnStatus::kFinished;
  LearnedModel model;  ///< the best epoch's weights
  std::vector<LearnEpoch> epochs;
  double seconds_flying = 0, seconds_training = 0;
};

/// Fits the network to `data` (seeded split, Adam on minibatches, early stopping with the best
/// weights kept). `epoch_done` after every epoch; `stop` cancels (the best model so far is
/// returned with kCancelled).
LearnResult fitLearnedModel(const LearnData& data, const Scenario& sc, const LearnSpec& spec,
                            const std::function<void(const LearnEpoch&)>& epoch_done = {},
                            const std::atomic<bool>* stop = nullptr);

/// Both steps: the flights of learningFlights(), then the fit. `phase(text)` names each step.
LearnResult learnModel(const Scenario& sc, const LearnSpec& spec,
                       const std::function<void(const std::string&, int, int)>& progress = {},
                       const std::function<void(const LearnEpoch&)>& epoch_done = {},
                       const std::atomic<bool>* stop = nullptr);

}  // namespace quadtrack
