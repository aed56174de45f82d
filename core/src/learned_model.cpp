#include "quadtrack/learned_model.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>

#include "json_reader.h"

namespace quadtrack {

using detail::json;

// ---------------------------------------------------------------------------------------------
// Inputs

LearnedFeatures learnedFeatures(const State& x, const Vec4& u, FeatureJacobianX* Fx,
                                FeatureJacobianU* Fu) {
  const double sf = std::sin(x[ix::phi]), cf = std::cos(x[ix::phi]);
  const double st = std::sin(x[ix::theta]), ct = std::cos(x[ix::theta]);
  const double sp = std::sin(x[ix::psi]), cp = std::cos(x[ix::psi]);
  // The thrust axis z_B = R_WB e3 (the third column of (2.4)).
  const Eigen::Vector3d zB(cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct);
  const double ubar = u.mean();
  LearnedFeatures f;
  f << x[ix::vx], x[ix::vy], x[ix::vz], zB, ubar * zB, x[ix::dphi], x[ix::dtheta], x[ix::dpsi], u;
  if (Fx) {
    // d z_B / d (phi, theta, psi), columns.
    Eigen::Matrix3d dz;
    dz.col(0) << -sf * st * cp + cf * sp, -sf * st * sp - cf * cp, -sf * ct;
    dz.col(1) << cf * ct * cp, cf * ct * sp, -cf * st;
    dz.col(2) << -cf * st * sp + sf * cp, cf * st * cp + sf * sp, 0;
    Fx->setZero();
    (*Fx)(0, ix::vx) = (*Fx)(1, ix::vy) = (*Fx)(2, ix::vz) = 1;
    const int angle[3] = {ix::phi, ix::theta, ix::psi};
    for (int j = 0; j < 3; ++j) {
      Fx->block<3, 1>(3, angle[j]) = dz.col(j);
      Fx->block<3, 1>(6, angle[j]) = ubar * dz.col(j);
    }
    (*Fx)(9, ix::dphi) = (*Fx)(10, ix::dtheta) = (*Fx)(11, ix::dpsi) = 1;
  }
  if (Fu) {
    Fu->setZero();
    for (int i = 0; i < 4; ++i) {
      Fu->block<3, 1>(6, i) = zB / 4;
      (*Fu)(12 + i, i) = 1;
    }
  }
  return f;
}

const std::vector<std::string>& learnedFeatureNames() {
  static const std::vector<std::string> names = {
      "vx",        "vy",   "vz",     "zB_x", "zB_y", "zB_z", "ubar_zB_x", "ubar_zB_y",
      "ubar_zB_z", "dphi", "dtheta", "dpsi", "u1",   "u2",   "u3",        "u4"};
  return names;
}

// ---------------------------------------------------------------------------------------------
// The network

Mlp::Mlp(const std::vector<int>& sizes, std::uint64_t seed) {
  // Glorot-uniform: U(-s, s), s = sqrt(6 / (n_in + n_out)); drawn from the raw 64-bit words of
  // mt19937_64 (fully specified by the standard, unlike the library's distributions), so that
  // a seed gives the same network everywhere.
  std::mt19937_64 rng(seed);
  auto uniform = [&rng] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  for (std::size_t l = 1; l < sizes.size(); ++l) {
    const int n_in = sizes[l - 1], n_out = sizes[l];
    const double s = std::sqrt(6.0 / (n_in + n_out));
    Eigen::MatrixXd w(n_out, n_in);
    for (int c = 0; c < n_in; ++c)
      for (int r = 0; r < n_out; ++r)
        w(r, c) = s * (2 * uniform() - 1);
    W.push_back(std::move(w));
    b.push_back(Eigen::VectorXd::Zero(n_out));
  }
}

std::vector<int> Mlp::sizes() const {
  std::vector<int> s;
  if (W.empty()) return s;
  s.push_back(inputs());
  for (const auto& w : W)
    s.push_back(static_cast<int>(w.rows()));
  return s;
}

long Mlp::parameterCount() const {
  long n = 0;
  for (std::size_t l = 0; l < W.size(); ++l)
    n += W[l].size() + b[l].size();
  return n;
}

Eigen::MatrixXd Mlp::forward(const Eigen::MatrixXd& X) const {
  Eigen::MatrixXd a = X;
  for (std::size_t l = 0; l < W.size(); ++l) {
    Eigen::MatrixXd z = W[l] * a;
    z.colwise() += b[l];
    a = l + 1 < W.size() ? Eigen::MatrixXd(z.array().tanh()) : z;
  }
  return a;
}

double Mlp::lossAndGradient(const Eigen::MatrixXd& X, const Eigen::MatrixXd& Y,
                            std::vector<Eigen::MatrixXd>& dW,
                            std::vector<Eigen::VectorXd>& db) const {
  const std::size_t L = W.size();
  std::vector<Eigen::MatrixXd> a(L + 1);  // a[0] = X, a[l] = layer l's output
  a[0] = X;
  for (std::size_t l = 0; l < L; ++l) {
    Eigen::MatrixXd z = W[l] * a[l];
    z.colwise() += b[l];
    a[l + 1] = l + 1 < L ? Eigen::MatrixXd(z.array().tanh()) : z;
  }
  const double scale = 1.0 / static_cast<double>(Y.size());
  Eigen::MatrixXd delta = (a[L] - Y) * scale;  // d loss / d z_L
  const double loss = 0.5 * (a[L] - Y).squaredNorm() * scale;
  dW.resize(L);
  db.resize(L);
  for (std::size_t l = L; l-- > 0;) {
    dW[l].noalias() = delta * a[l].transpose();
    db[l] = delta.rowwise().sum();
    if (l > 0) {
      // Through W_l, then through tanh: d tanh = 1 - tanh^2.
      Eigen::MatrixXd back = W[l].transpose() * delta;
      delta = back.array() * (1 - a[l].array().square());
    }
  }
  return loss;
}

// ---------------------------------------------------------------------------------------------
// The learned model

Eigen::Vector3d LearnedModel::residual(const State& x, const Vec4& u,
                                       Eigen::Matrix<double, 3, 12>* Jx,
                                       Eigen::Matrix<double, 3, 4>* Ju) const {
  using Vec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxHiddenWidth, 1>;
  using Rows = Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, kMaxHiddenWidth>;
  const bool jac = Jx || Ju;
  FeatureJacobianX Fx;
  FeatureJacobianU Fu;
  const LearnedFeatures f = learnedFeatures(x, u, jac ? &Fx : nullptr, jac ? &Fu : nullptr);
  const LearnedFeatures inv_std = in_std.cwiseInverse();
  // Forward, keeping each hidden layer's output for the Jacobian.
  std::array<Vec, kMaxHiddenLayers + 1> a;
  const std::size_t L = net.W.size();
  a[0] = (f - in_mean).cwiseProduct(inv_std);
  for (std::size_t l = 0; l + 1 < L; ++l)
    a[l + 1] = (net.W[l] * a[l] + net.b[l]).array().tanh();
  const Eigen::Vector3d z = net.W[L - 1] * a[L - 1] + net.b[L - 1];
  const Eigen::Vector3d y =
      out_mean + linear * a[0].head<kLearnedInputs>() + net_scale.cwiseProduct(z);
  if (jac) {
    // Reverse mode (three outputs against 16 inputs): G = d y / d a_l, from the output layer
    // back through each tanh (derivative 1 - a^2) and weight matrix.
    Rows G = net_scale.asDiagonal() * net.W[L - 1];
    for (std::size_t l = L - 1; l-- > 0;) {
      const Rows Gd = G * (1 - a[l + 1].array().square()).matrix().asDiagonal();
      G.noalias() = Gd * net.W[l];
    }
    const Eigen::Matrix<double, 3, kLearnedInputs> Jf = (G + linear) * inv_std.asDiagonal();
    if (Jx) Jx->noalias() = Jf * Fx;
    if (Ju) Ju->noalias() = Jf * Fu;
  }
  return y;
}

Eigen::MatrixXd LearnedModel::residuals(const Eigen::MatrixXd& F) const {
  Eigen::MatrixXd Z = (F.colwise() - in_mean).array().colwise() / in_std.array();
  Eigen::MatrixXd Y = net.forward(Z).array().colwise() * net_scale.array();
  Y.noalias() += linear * Z;
  return Y.colwise() + out_mean;
}

std::string fnv1aHex(const std::string& text) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

namespace {
using ojson = nlohmann::ordered_json;

template <class V>
ojson numbers(const V& v) {
  ojson a = ojson::array();
  for (Eigen::Index i = 0; i < v.size(); ++i)
    a.push_back(v[i]);
  return a;
}

/// Reads an array of n finite numbers into out; records the problem under `field`.
template <class V>
bool readNumbers(const json* j, const std::string& field, int n, V& out, Issues& issues) {
  if (!j) {
    issues.push_back({field, "", "missing required field"});
    return false;
  }
  if (!j->is_array() || static_cast<int>(j->size()) != n) {
    issues.push_back(
        {field, detail::describe(*j), "must be an array of " + std::to_string(n) + " numbers"});
    return false;
  }
  for (int i = 0; i < n; ++i) {
    const json& v = (*j)[static_cast<std::size_t>(i)];
    if (!v.is_number() || !std::isfinite(v.get<double>())) {
      issues.push_back(
          {field + "[" + std::to_string(i) + "]", detail::describe(v), "must be a finite number"});
      return false;
    }
    out[i] = v.get<double>();
  }
  return true;
}
}  // namespace

std::string LearnedModel::toJson() const {
  ojson j;
  j["format"] = kFormat;
  j["version"] = kVersion;
  j["description"] =
      "Residual world-frame acceleration [m/s^2] the nominal model (2.22) misses, learned by "
      "quadtrack --learn (docs/model.md §18)";
  j["inputs"] = learnedFeatureNames();
  j["outputs"] = {"a_x", "a_y", "a_z"};
  j["activation"] = "tanh";
  j["nominal_vehicle"] = {{"mass", nominal_mass_kg}, {"hover_speed", nominal_hover_radps}};
  j["input_mean"] = numbers(in_mean);
  j["input_std"] = numbers(in_std);
  j["output_mean"] = numbers(out_mean);
  ojson lin = ojson::array();
  for (int r = 0; r < 3; ++r)
    lin.push_back(numbers(linear.row(r)));
  j["linear"] = lin;
  j["net_scale"] = numbers(net_scale);
  ojson layers = ojson::array();
  for (std::size_t l = 0; l < net.W.size(); ++l) {
    ojson w = ojson::array();
    for (Eigen::Index r = 0; r < net.W[l].rows(); ++r)
      w.push_back(numbers(net.W[l].row(r)));
    layers.push_back({{"weights", w}, {"bias", numbers(net.b[l])}});
  }
  j["layers"] = layers;
  j["training"] = {{"scenario", info.scenario},
                   {"seed", info.seed},
                   {"flights", info.flights},
                   {"train_samples", info.train_samples},
                   {"validation_samples", info.validation_samples},
                   {"epochs", info.epochs},
                   {"best_epoch", info.best_epoch},
                   {"window", info.window_s},
                   {"train_rms", info.train_rms},
                   {"validation_rms", info.validation_rms},
                   {"linear_validation_rms", info.linear_validation_rms},
                   {"nominal_validation_rms", info.nominal_validation_rms},
                   {"train_curve", info.train_curve},
                   {"validation_curve", info.validation_curve}};
  return j.dump(1) + "\n";
}

LearnedModel LearnedModel::fromJson(const std::string& text, const std::string& source,
                                    const std::string& field) {
  json j;
  try {
    j = detail::parseJsonText(text, source);
  } catch (const InputError& e) {
    Issues issues;
    for (const Issue& i : e.issues())
      issues.push_back({field, source, "is not a model file: " + i.message()});
    throw InputError(std::move(issues));
  }
  Issues issues;
  const std::string p = field + " (" + source + ")";
  auto fail = [&](const std::string& key, const std::string& value, const std::string& why) {
    issues.push_back({p + ": " + key, value, why});
  };
  if (!j.is_object()) {
    fail("(top level)", detail::describe(j), "must be a JSON object of a learned model");
    throw InputError(std::move(issues));
  }
  if (!j.contains("format") || j["format"] != kFormat) {
    fail("format", j.contains("format") ? detail::describe(j["format"]) : "",
         std::string("must be \"") + kFormat + "\": the file quadtrack --learn writes");
    throw InputError(std::move(issues));
  }
  if (!j.contains("version") || !j["version"].is_number_integer() || j["version"] != kVersion)
    fail("version", j.contains("version") ? detail::describe(j["version"]) : "",
         "must be " + std::to_string(kVersion) + " (this QuadTrack reads version " +
             std::to_string(kVersion) + "; learn the model again)");
  if (!j.contains("inputs") || j["inputs"] != json(learnedFeatureNames()))
    fail("inputs", j.contains("inputs") ? detail::describe(j["inputs"]) : "",
         "must be the 16 inputs of docs/model.md §18.1, in order");
  if (!j.contains("outputs") || j["outputs"] != json({"a_x", "a_y", "a_z"}))
    fail("outputs", j.contains("outputs") ? detail::describe(j["outputs"]) : "",
         "must be [\"a_x\", \"a_y\", \"a_z\"]");
  if (!j.contains("activation") || j["activation"] != "tanh")
    fail("activation", j.contains("activation") ? detail::describe(j["activation"]) : "",
         "must be \"tanh\"");
  LearnedModel m;
  auto get = [&](const char* k) -> const json* { return j.contains(k) ? &j[k] : nullptr; };
  readNumbers(get("input_mean"), p + ": input_mean", kLearnedInputs, m.in_mean, issues);
  readNumbers(get("input_std"), p + ": input_std", kLearnedInputs, m.in_std, issues);
  readNumbers(get("output_mean"), p + ": output_mean", 3, m.out_mean, issues);
  readNumbers(get("net_scale"), p + ": net_scale", 3, m.net_scale, issues);
  if (const json* lin = get("linear"); !lin || !lin->is_array() || lin->size() != 3) {
    fail("linear", lin ? detail::describe(*lin) : "", "must be 3 rows of 16 numbers");
  } else {
    Eigen::Matrix<double, 1, kLearnedInputs> row;
    for (int r = 0; r < 3; ++r)
      if (readNumbers(&(*lin)[static_cast<std::size_t>(r)],
                      p + ": linear[" + std::to_string(r) + "]", kLearnedInputs, row, issues))
        m.linear.row(r) = row;
  }
  for (int i = 0; i < kLearnedInputs; ++i)
    if (!(m.in_std[i] > 0))
      fail("input_std[" + std::to_string(i) + "]", formatNumber(m.in_std[i]), "must be > 0");
  for (int i = 0; i < 3; ++i)
    if (!(m.net_scale[i] > 0))
      fail("net_scale[" + std::to_string(i) + "]", formatNumber(m.net_scale[i]), "must be > 0");
  if (const json* nv = get("nominal_vehicle"); nv && nv->is_object()) {
    auto scalar = [&](const char* k, double& out) {
      const json* v = nv->contains(k) ? &(*nv)[k] : nullptr;
      if (!v || !v->is_number() || !(v->get<double>() > 0) || !std::isfinite(v->get<double>()))
        fail(std::string("nominal_vehicle.") + k, v ? detail::describe(*v) : "",
             "must be a finite number > 0");
      else
        out = v->get<double>();
    };
    scalar("mass", m.nominal_mass_kg);
    scalar("hover_speed", m.nominal_hover_radps);
  } else {
    fail("nominal_vehicle", nv ? detail::describe(*nv) : "",
         "must be an object {\"mass\": kg, \"hover_speed\": rad/s}");
  }
  const json* layers = get("layers");
  if (!layers || !layers->is_array() || layers->size() < 1 ||
      layers->size() > static_cast<std::size_t>(kMaxHiddenLayers + 1)) {
    fail("layers", layers ? detail::describe(*layers) : "",
         "must be an array of 1 to " + std::to_string(kMaxHiddenLayers + 1) + " layers");
  } else {
    int n_in = kLearnedInputs;
    for (std::size_t l = 0; l < layers->size() && issues.empty(); ++l) {
      const std::string lf = "layers[" + std::to_string(l) + "]";
      const json& L = (*layers)[l];
      const bool last = l + 1 == layers->size();
      if (!L.is_object() || !L.contains("weights") || !L["weights"].is_array() ||
          !L.contains("bias") || !L["bias"].is_array()) {
        fail(lf, detail::describe(L), "must be an object {\"weights\": rows, \"bias\": [...]}");
        break;
      }
      const int n_out = static_cast<int>(L["weights"].size());
      if (last ? n_out != 3 : (n_out < 1 || n_out > kMaxHiddenWidth)) {
        fail(lf + ".weights", std::to_string(n_out) + " rows",
             last ? std::string("must have 3 rows (the outputs)")
                  : "must have 1 to " + std::to_string(kMaxHiddenWidth) + " rows");
        break;
      }
      Eigen::MatrixXd w(n_out, n_in);
      Eigen::VectorXd row(n_in), bias(n_out);
      for (int r = 0; r < n_out && issues.empty(); ++r) {
        if (readNumbers(&L["weights"][static_cast<std::size_t>(r)],
                        p + ": " + lf + ".weights[" + std::to_string(r) + "]", n_in, row, issues))
          w.row(r) = row.transpose();
      }
      readNumbers(&L["bias"], p + ": " + lf + ".bias", n_out, bias, issues);
      m.net.W.push_back(std::move(w));
      m.net.b.push_back(std::move(bias));
      n_in = n_out;
    }
  }
  if (const json* t = get("training"); t && t->is_object()) {
    // Informative only: read what is there, never refuse a file for it.
    // (Finite numbers only, and whole counts clamped before the cast: a file's 1e300 must
    // neither overflow an int nor fail to write back as it was read.)
    auto num = [&](const char* k, double d) {
      if (!t->contains(k) || !(*t)[k].is_number()) return d;
      const double v = (*t)[k].get<double>();
      return std::isfinite(v) ? v : d;
    };
    auto count = [&](const char* k) { return std::clamp(std::floor(num(k, 0)), 0.0, 1e9); };
    if (t->contains("scenario") && (*t)["scenario"].is_string())
      m.info.scenario = (*t)["scenario"].get<std::string>();
    m.info.seed = static_cast<std::uint64_t>(std::clamp(std::floor(num("seed", 0)), 0.0, 0x1p53));
    m.info.flights = static_cast<int>(count("flights"));
    m.info.train_samples = static_cast<long>(count("train_samples"));
    m.info.validation_samples = static_cast<long>(count("validation_samples"));
    m.info.epochs = static_cast<int>(count("epochs"));
    m.info.best_epoch = static_cast<int>(count("best_epoch"));
    m.info.window_s = num("window", 0);
    m.info.train_rms = num("train_rms", 0);
    m.info.validation_rms = num("validation_rms", 0);
    m.info.nominal_validation_rms = num("nominal_validation_rms", 0);
    m.info.linear_validation_rms = num("linear_validation_rms", 0);
    for (const char* k : {"train_curve", "validation_curve"}) {
      auto& curve = std::string(k) == "train_curve" ? m.info.train_curve : m.info.validation_curve;
      if (t->contains(k) && (*t)[k].is_array())
        for (const json& v : (*t)[k])
          if (v.is_number() && std::isfinite(v.get<double>()) && curve.size() < 100000)
            curve.push_back(v.get<double>());
    }
  }
  if (!issues.empty()) throw InputError(std::move(issues));
  m.digest = fnv1aHex(text);
  return m;
}

Issues LearnedModel::compatibility(const VehicleParams& v, const std::string& field,
                                   const std::string& value) const {
  Issues issues;
  auto differs = [](double a, double b) { return std::abs(a - b) > 1e-9 * std::abs(b); };
  if (differs(v.mass_kg, nominal_mass_kg) || differs(v.hoverSpeed(), nominal_hover_radps))
    issues.push_back({field, value,
                      "was learned against a controller vehicle of mass " +
                          formatNumber(nominal_mass_kg) + " kg and hover speed " +
                          formatDisplay(nominal_hover_radps) +
                          " rad/s; this scenario's vehicle has " + formatNumber(v.mass_kg) +
                          " kg and " + formatDisplay(v.hoverSpeed()) +
                          " rad/s: learn it again for this vehicle (quadtrack --learn)"});
  return issues;
}

}  // namespace quadtrack
