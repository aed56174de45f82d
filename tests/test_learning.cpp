// The learned model correction of the NMPC (docs/model.md §18): the network's gradients and
// Jacobians against central differences, the model file (exact round trip, refusals naming the
// field), learning from flights (deterministic; it lowers the one-step prediction error on
// flights it never saw) and the NMPC flying with it under plant mismatch.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "cli_helpers.h"
#include "quadtrack/learning.h"
#include "quadtrack/metrics.h"
#include "quadtrack/nmpc.h"
#include "quadtrack/simulation.h"
#include "scratch_dir.h"

namespace quadtrack {
namespace {

using testing_support::cli;

/// The mismatch of the README's comparison: the simulated vehicle 30 % heavier than the
/// controller's, drag 0.3 N s/m per axis, a 1.5 m/s wind along x.
Scenario mismatchCircle() {
  return applyOverrides(*preset("mpc-circle"),
                        {"controller=nmpc", "plant.mass=1.3", "plant.drag=[0.3,0.3,0.3]",
                         "environment.wind.constant=[1.5,0,0]"});
}

/// A small learning run (a few seconds in a release build, within a minute under ASan).
LearnSpec smallSpec() {
  LearnSpec s;
  s.excitation_flights = 4;
  s.flight_duration_s = 15;
  s.stride_s = 0.02;
  s.max_epochs = 80;
  s.patience = 15;
  return s;
}

/// A random model: random weights, normalisation and nominal vehicle of `v`.
LearnedModel randomModel(const VehicleParams& v, std::uint64_t seed) {
  LearnedModel m;
  m.net = Mlp({kLearnedInputs, 9, 7, 3}, seed);
  std::mt19937_64 rng(seed + 1);
  auto u = [&rng] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  for (auto& b : m.net.b)
    for (Eigen::Index i = 0; i < b.size(); ++i)
      b[i] = u() - 0.5;
  for (int i = 0; i < kLearnedInputs; ++i) {
    m.in_mean[i] = u() - 0.5;
    m.in_std[i] = 0.3 + u();
  }
  m.out_mean = Eigen::Vector3d(0.1, -0.2, -2.0);
  m.net_scale = Eigen::Vector3d(0.5, 0.7, 1.1);
  for (Eigen::Index i = 0; i < m.linear.size(); ++i)
    m.linear.data()[i] = u() - 0.5;
  m.nominal_mass_kg = v.mass_kg;
  m.nominal_hover_radps = v.hoverSpeed();
  return m;
}

State someState() {
  State x;
  x << 0.3, 1.2, -0.4, -0.8, 2.0, 0.5, 0.21, -0.4, -0.17, 0.3, 0.9, 0.25;
  return x;
}

TEST(Mlp, GradientEqualsCentralDifferencesOfTheLoss) {
  // Back-propagation against (L(w + h) - L(w - h)) / 2h for every weight and bias; the loss is
  // smooth (tanh), h = 1e-6 gives ~1e-9 relative agreement, asserted at 1e-6.
  Mlp net({5, 6, 4, 3}, 7);
  std::mt19937_64 rng(3);
  auto u = [&rng] { return static_cast<double>(rng() >> 11) * 0x1.0p-53 - 0.5; };
  Eigen::MatrixXd X(5, 11), Y(3, 11);
  for (Eigen::Index i = 0; i < X.size(); ++i)
    X.data()[i] = 2 * u();
  for (Eigen::Index i = 0; i < Y.size(); ++i)
    Y.data()[i] = u();
  for (auto& b : net.b)
    for (Eigen::Index i = 0; i < b.size(); ++i)
      b[i] = u();
  std::vector<Eigen::MatrixXd> dW, dWn;
  std::vector<Eigen::VectorXd> db, dbn;
  net.lossAndGradient(X, Y, dW, db);
  const double h = 1e-6;
  auto loss = [&](Mlp& n) { return n.lossAndGradient(X, Y, dWn, dbn); };
  double worst = 0;
  for (std::size_t l = 0; l < net.W.size(); ++l) {
    for (Eigen::Index i = 0; i < net.W[l].size(); ++i) {
      Mlp p = net, m = net;
      p.W[l].data()[i] += h;
      m.W[l].data()[i] -= h;
      const double fd = (loss(p) - loss(m)) / (2 * h);
      worst = std::max(worst, std::abs(fd - dW[l].data()[i]) / std::max(1e-3, std::abs(fd)));
    }
    for (Eigen::Index i = 0; i < net.b[l].size(); ++i) {
      Mlp p = net, m = net;
      p.b[l][i] += h;
      m.b[l][i] -= h;
      const double fd = (loss(p) - loss(m)) / (2 * h);
      worst = std::max(worst, std::abs(fd - db[l][i]) / std::max(1e-3, std::abs(fd)));
    }
  }
  EXPECT_LT(worst, 1e-6);
}

TEST(LearnedModel, ResidualJacobiansEqualCentralDifferences) {
  // d a / d x and d a / d u through the inputs (thrust axis, thrust along it) and the network.
  const VehicleParams v;
  const LearnedModel m = randomModel(v, 11);
  const State x = someState();
  const Vec4 u(1.1, 0.9, 1.05, 0.97);
  Eigen::Matrix<double, 3, 12> Jx;
  Eigen::Matrix<double, 3, 4> Ju;
  const Eigen::Vector3d a = m.residual(x, u, &Jx, &Ju);
  EXPECT_EQ(a, m.residual(x, u)) << "the Jacobian must not change the value";
  const double h = 1e-6;
  for (int j = 0; j < 12; ++j) {
    State p = x, q = x;
    p[j] += h;
    q[j] -= h;
    const Eigen::Vector3d fd = (m.residual(p, u) - m.residual(q, u)) / (2 * h);
    EXPECT_LT((fd - Jx.col(j)).norm(), 1e-6 * std::max(1.0, fd.norm())) << "state " << j;
  }
  for (int j = 0; j < 4; ++j) {
    Vec4 p = u, q = u;
    p[j] += h;
    q[j] -= h;
    const Eigen::Vector3d fd = (m.residual(x, p) - m.residual(x, q)) / (2 * h);
    EXPECT_LT((fd - Ju.col(j)).norm(), 1e-6 * std::max(1.0, fd.norm())) << "input " << j;
  }
  // The batch form gives the same residual (what the training and predictionRms use).
  Eigen::MatrixXd F(kLearnedInputs, 1);
  F.col(0) = learnedFeatures(x, u);
  EXPECT_LT((m.residuals(F).col(0) - a).norm(), 1e-12);
}

TEST(LearnedModel, NmpcModelJacobiansIncludeTheLearnedResidual) {
  // The prediction model with the correction: f + [0 a 0 ...] and A, B with its Jacobians,
  // against central differences of the whole derivative.
  const VehicleParams v;
  NmpcModel model(v);
  model.setLearned(std::make_shared<const LearnedModel>(randomModel(v, 5)));
  const State x = someState();
  const Vec4 u(1.2, 0.8, 1.1, 0.95);
  Mat12 A;
  Mat12x4 B;
  const State f = model.derivative(x, u, A, B);
  NmpcModel nominal(v);
  EXPECT_GT((f - nominal.derivative(x, u)).norm(), 0.1) << "the residual is added";
  const double h = 1e-6;
  for (int j = 0; j < 12; ++j) {
    State p = x, q = x;
    p[j] += h;
    q[j] -= h;
    const State fd = (model.derivative(p, u) - model.derivative(q, u)) / (2 * h);
    EXPECT_LT((fd - A.col(j)).norm(), 1e-6 * std::max(1.0, fd.norm())) << "state " << j;
  }
  for (int j = 0; j < 4; ++j) {
    Vec4 p = u, q = u;
    p[j] += h;
    q[j] -= h;
    const State fd = (model.derivative(x, p) - model.derivative(x, q)) / (2 * h);
    EXPECT_LT((fd - B.col(j)).norm(), 1e-6 * std::max(1.0, fd.norm())) << "input " << j;
  }
}

TEST(LearnedModel, TheFileReadsBackToTheSameModelBitForBit) {
  const VehicleParams v;
  LearnedModel m = randomModel(v, 21);
  m.info.scenario = "test";
  m.info.train_curve = {0.5, 0.25};
  const std::string text = m.toJson();
  const LearnedModel r = LearnedModel::fromJson(text, "m.json");
  for (std::size_t l = 0; l < m.net.W.size(); ++l) {
    EXPECT_EQ(r.net.W[l], m.net.W[l]);
    EXPECT_EQ(r.net.b[l], m.net.b[l]);
  }
  EXPECT_EQ(r.in_mean, m.in_mean);
  EXPECT_EQ(r.in_std, m.in_std);
  EXPECT_EQ(r.residual(someState(), Vec4::Ones()), m.residual(someState(), Vec4::Ones()));
  EXPECT_EQ(r.toJson(), text);
  EXPECT_EQ(r.digest, fnv1aHex(text));
  EXPECT_EQ(r.digest.size(), 16u);
}

/// The messages of a refused model file, one per line.
std::string refusal(const std::string& text) {
  try {
    LearnedModel::fromJson(text, "bad.json", "nmpc.learned_model");
  } catch (const InputError& e) {
    std::string all;
    for (const Issue& i : e.issues())
      all += i.message() + "\n";
    return all;
  }
  return "";
}

TEST(LearnedModel, ABadFileIsRefusedNamingTheFieldAndTheValue) {
  const VehicleParams v;
  const nlohmann::json good = nlohmann::json::parse(randomModel(v, 2).toJson());
  auto with = [&](const std::string& pointer, const nlohmann::json& value) {
    nlohmann::json j = good;
    j[nlohmann::json::json_pointer(pointer)] = value;
    return j.dump();
  };
  EXPECT_NE(refusal("{"), "");
  EXPECT_NE(refusal("[1, 2]").find("(top level)"), std::string::npos);
  EXPECT_NE(refusal(with("/format", "other")).find("format"), std::string::npos);
  EXPECT_NE(refusal(with("/version", 2)).find("version"), std::string::npos);
  EXPECT_NE(refusal(with("/input_std/3", 0)).find("input_std[3]"), std::string::npos);
  EXPECT_NE(refusal(with("/input_mean/2", "x")).find("input_mean[2]"), std::string::npos);
  EXPECT_NE(refusal(with("/layers/1/bias", nlohmann::json::array({1, 2}))).find("layers[1].bias"),
            std::string::npos);
  EXPECT_NE(refusal(with("/layers/0/weights/0", nlohmann::json::array({1.0})))
                .find("layers[0].weights[0]"),
            std::string::npos);
  EXPECT_NE(refusal(with("/nominal_vehicle/mass", -1)).find("nominal_vehicle.mass"),
            std::string::npos);
  EXPECT_NE(refusal(with("/inputs/0", "speed")).find("inputs"), std::string::npos);
  // Every message names the scenario field and the file.
  EXPECT_NE(refusal(with("/version", 2)).find("nmpc.learned_model (bad.json)"), std::string::npos);
  EXPECT_EQ(refusal(good.dump()), "");
}

TEST(LearnedModel, AScenarioRefusesAMissingOrForeignModel) {
  const std::filesystem::path dir = testing_support::scratchDir("qt-learned-test");
  Scenario sc = mismatchCircle();
  try {
    applyOverride(sc, "nmpc.learned_model=" + (dir / "missing.json").string());
    ADD_FAILURE() << "a missing file was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.issues().at(0).field, "nmpc.learned_model");
    EXPECT_NE(e.issues().at(0).allowed.find("quadtrack --learn"), std::string::npos);
  }
  // A model learned against another controller vehicle (mass 2 kg) is refused with both masses.
  VehicleParams other;
  other.mass_kg = 2;
  { std::ofstream(dir / "foreign.json") << randomModel(other, 1).toJson(); }
  try {
    applyOverride(sc, "nmpc.learned_model=" + (dir / "foreign.json").string());
    ADD_FAILURE() << "a model of another vehicle was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(e.issues().at(0).allowed.find("mass 2 kg"), std::string::npos)
        << e.issues().at(0).message();
  }
  // A device or an empty file is refused without reading it.
  EXPECT_THROW(applyOverride(sc, "nmpc.learned_model=/dev/zero"), InputError);
  std::filesystem::remove_all(dir);
}

/// One learned model for the tests below (learning costs seconds; shared).
class Learned : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    sc_ = new Scenario(mismatchCircle());
    result_ = new LearnResult(learnModel(*sc_, smallSpec()));
  }
  static void TearDownTestSuite() {
    delete result_;
    delete sc_;
  }
  static Scenario* sc_;
  static LearnResult* result_;
};
Scenario* Learned::sc_ = nullptr;
LearnResult* Learned::result_ = nullptr;

TEST_F(Learned, ItLowersTheOneStepPredictionErrorOnFlightsItNeverSaw) {
  // Held-out flights: other manoeuvres (another seed), not the scenario. The nominal model's
  // one-step residual there is ~3 m/s^2 (mostly the 30 % mass error: 0.23 g); measured with
  // the learned model 9.5e-4 m/s^2 (this small spec). Asserted: at most a hundredth.
  LearnSpec other = smallSpec();
  other.seed = 99;
  other.excitation_flights = 3;
  std::vector<Scenario> flights = learningFlights(*sc_, other);
  flights.erase(flights.begin());
  const LearnData held_out = collectLearningData(flights, *sc_, other);
  ASSERT_GT(held_out.X.cols(), 1000);
  const double nominal = predictionRms(held_out, nullptr);
  const double learned = predictionRms(held_out, &result_->model);
  EXPECT_GT(nominal, 1.0);
  std::printf("held-out one-step RMS: nominal %.4g, learned %.4g m/s^2\n", nominal, learned);
  EXPECT_LT(learned, 0.01 * nominal) << "nominal " << nominal << ", learned " << learned;
  // The model's own record agrees: it learned on its training data and validated on its blocks.
  const LearnedModelInfo& i = result_->model.info;
  EXPECT_LT(i.validation_rms, 0.01 * i.nominal_validation_rms);
  EXPECT_LE(i.validation_rms, i.linear_validation_rms) << "epoch 0 is the linear path alone";
  EXPECT_GT(i.train_samples, 4 * i.validation_samples / 2);
  int best = 0;
  double v = 1e300;
  for (const LearnEpoch& e : result_->epochs)
    if (e.validation_rms < v) v = e.validation_rms, best = e.epoch;
  EXPECT_EQ(i.best_epoch, best) << "the best epoch's weights are kept";
}

TEST_F(Learned, TheNmpcWithItTracksBetterThanTheNmpcAloneUnderMismatch) {
  // README comparison, circle with mismatch, 20 s: the plain NMPC keeps ~0.27 m of offset
  // (the thrust it thinks hovers lifts 1/1.3 of the vehicle); with the learned model of this
  // small spec 0.18 mm. Asserted: below 0.5 mm, which also needs the thrust target of the
  // corrected model (§18.3: with the nominal hover as the input weight's target it was 0.86 mm).
  Scenario plain = *sc_;
  plain.duration_s = 12;
  Scenario with = plain;
  with.nmpc.learned = std::make_shared<const LearnedModel>(result_->model);
  with.nmpc.learned_model = with.nmpc.learned_loaded = "memory";
  auto rmse = [](const Scenario& s) {
    Simulation sim(s);
    EXPECT_EQ(sim.run(), RunStatus::kFinished);
    double sum = 0;
    long n = 0;
    for (const Sample& smp : sim.log())
      if (smp.t >= s.duration_s / 2) {
        sum += (smp.s[ix::x] - smp.pos_ref.x()) * (smp.s[ix::x] - smp.pos_ref.x()) +
               (smp.s[ix::y] - smp.pos_ref.y()) * (smp.s[ix::y] - smp.pos_ref.y()) +
               (smp.s[ix::z] - smp.pos_ref.z()) * (smp.s[ix::z] - smp.pos_ref.z());
        ++n;
      }
    return std::sqrt(sum / n);
  };
  const double e_plain = rmse(plain), e_learned = rmse(with);
  std::printf("last-half RMSE: NMPC %.4g m, NMPC + learned model %.4g m\n", e_plain, e_learned);
  EXPECT_GT(e_plain, 0.1);
  EXPECT_LT(e_learned, 0.5e-3) << "plain " << e_plain << " m, learned " << e_learned << " m";
}

TEST_F(Learned, AsTheEsspcsFeedForwardItRemovesMostOfTheOffset) {
  // mpc.learned_feedforward: the residual as a known input disturbance of each subsystem. The
  // plain E-SSPC keeps 0.15 m under the mismatch; with the feed-forward, 20 s: 0.12 mm.
  // Asserted: below 1 mm.
  Scenario plain = *sc_;
  plain.controller = ControllerType::kMpc;
  plain.duration_s = 20;
  Scenario with = plain;
  with.mpc.learned_feedforward = true;
  with.nmpc.learned = std::make_shared<const LearnedModel>(result_->model);
  with.nmpc.learned_model = with.nmpc.learned_loaded = "memory";
  const auto rmse = [](const Scenario& s) {
    Simulation sim(s);
    EXPECT_EQ(sim.run(), RunStatus::kFinished);
    return summarize(sim, 0).rmse_pos_last_half.value_or(NAN);
  };
  const double e_plain = rmse(plain), e_ff = rmse(with);
  std::printf("E-SSPC last-half RMSE: %.4g m, with the learned feed-forward %.4g m\n", e_plain,
              e_ff);
  EXPECT_GT(e_plain, 0.1);
  EXPECT_LT(e_ff, 1e-3);
  // Without a model file the switch is refused, naming both fields.
  try {
    applyOverride(plain, "mpc.learned_feedforward=true");
    ADD_FAILURE() << "accepted without a model";
  } catch (const InputError& e) {
    EXPECT_EQ(e.issues().at(0).field, "mpc.learned_feedforward");
    EXPECT_NE(e.issues().at(0).allowed.find("nmpc.learned_model"), std::string::npos);
  }
}

TEST(Learning, TheNetworkLearnsWhatTheLinearPathCannot) {
  // Synthetic data whose targets are not linear in the inputs (sin, a product, |.|): the linear
  // path leaves most of them, the network must take the validation error well below that
  // (measured: 0.042 m/s^2 against 0.62 for the linear path). Asserted: a fifth.
  const Scenario sc = mismatchCircle();
  LearnData d;
  const int n = 1500;
  d.X.resize(kLearnedInputs, n);
  d.Y.resize(3, n);
  std::mt19937_64 rng(4);
  auto u = [&rng] { return static_cast<double>(rng() >> 11) * 0x1.0p-53 * 2 - 1; };
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < kLearnedInputs; ++i)
      d.X(i, j) = u();
    d.Y.col(j) << std::sin(3 * d.X(0, j)), d.X(1, j) * d.X(2, j), std::abs(d.X(3, j)) + d.X(4, j);
    d.flight.push_back(0);
    d.block.push_back(j / 50);
  }
  d.flights = 1;
  d.blocks = n / 50;
  LearnSpec spec;
  spec.max_epochs = 100;
  spec.learning_rate = 1e-2;
  const LearnResult r = fitLearnedModel(d, sc, spec);
  const LearnedModelInfo& i = r.model.info;
  std::printf("synthetic: linear path %.4f, with the network %.4f\n", i.linear_validation_rms,
              i.validation_rms);
  EXPECT_GT(i.linear_validation_rms, 0.2);
  EXPECT_LT(i.validation_rms, 0.2 * i.linear_validation_rms);
}

TEST(Learning, TheSameSeedLearnsTheSameFile) {
  LearnSpec s;
  s.excitation_flights = 1;
  s.flight_duration_s = 6;
  s.max_epochs = 4;
  s.stride_s = 0.05;
  const Scenario sc = mismatchCircle();
  const std::string a = learnModel(sc, s).model.toJson();
  EXPECT_EQ(a, learnModel(sc, s).model.toJson());
  s.seed = 2;
  EXPECT_NE(a, learnModel(sc, s).model.toJson());
}

TEST(Learning, TheCommandLineWritesAModelTheNmpcFliesWith) {
  const std::filesystem::path dir = testing_support::scratchDir("qt-learn-cli");
  const std::string spec = (dir / "spec.json").string(), model = (dir / "m.json").string();
  std::ofstream(spec) << R"({"seed": 3, "hidden": [16], "excitation_flights": 1,
                             "flight_duration": 6, "max_epochs": 3, "stride": 0.05})";
  const std::vector<std::string> mismatch = {"--set",          "controller=nmpc", "--set",
                                             "plant.mass=1.3", "--set",           "duration=2"};
  std::vector<std::string> args = {"--learn", "--scenario", "mpc-circle", "--spec",
                                   spec,      "--out",      model};
  args.insert(args.end(), mismatch.begin(), mismatch.end());
  const auto r = cli(args);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("one-step residual on the validation data"), std::string::npos) << r.out;
  std::vector<std::string> fly = {
      "--headless", "--scenario", "mpc-circle", "--set", "nmpc.learned_model=" + model,
      "--summary",  "-"};
  fly.insert(fly.end(), mismatch.begin(), mismatch.end());
  const auto f = cli(fly);
  EXPECT_EQ(f.code, 0) << f.err;
  // The run names the model it flew with: the file and the digest of its text.
  std::ifstream in(model);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(f.out.find("\"fnv1a64\": \"" + fnv1aHex(text) + "\""), std::string::npos) << f.out;
  // Refusals name the option or the spec's field, and write nothing.
  std::ofstream(spec) << R"({"hidden": [0], "epochs": 3})";
  const auto bad = cli(
      {"--learn", "--scenario", "mpc-circle", "--spec", spec, "--out", (dir / "n.json").string()});
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("epochs: unknown field (valid: seed, hidden,"), std::string::npos)
      << bad.err;
  std::ofstream(spec) << R"({"hidden": [0]})";
  const auto bad2 = cli(
      {"--learn", "--scenario", "mpc-circle", "--spec", spec, "--out", (dir / "n.json").string()});
  EXPECT_NE(bad2.err.find("hidden[0]"), std::string::npos) << bad2.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "n.json"));
  EXPECT_EQ(cli({"--learn", "--scenario", "mpc-circle"}).code, 2);  // no --out
  EXPECT_NE(cli({"--learn", "--out", model}).err.find("--scenario"), std::string::npos);
  EXPECT_NE(cli({"--learn", "--scenario", "openloop-roll", "--out", (dir / "n.json").string()})
                .err.find("open loop"),
            std::string::npos);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace quadtrack
