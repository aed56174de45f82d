#include "quadtrack/dynamics.h"

#include <cmath>
#include <cstring>

#include "quadtrack/integrator.h"
#include "trig_table.inc"  // generated at build time (core/CMakeLists.txt)

namespace quadtrack {

State makeState(const Eigen::Vector3d& p, const Eigen::Vector3d& v, const Eigen::Vector3d& e,
                const Eigen::Vector3d& de) {
  State s;
  s << p.x(), v.x(), p.y(), v.y(), p.z(), v.z(), e.x(), de.x(), e.y(), de.y(), e.z(), de.z();
  return s;
}

Eigen::Matrix3d rotationWB(double phi, double theta, double psi) {
  const double cf = std::cos(phi), sf = std::sin(phi);
  const double ct = std::cos(theta), st = std::sin(theta);
  const double cp = std::cos(psi), sp = std::sin(psi);
  Eigen::Matrix3d R;
  R << cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,  //
      sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf,   //
      -st, ct * sf, ct * cf;
  return R;
}

PlantInput makePlantInput(const VehicleParams& p, const Vec4& w) {
  PlantInput in;
  in.U = mixSquared(p, w.cwiseProduct(w));
  const double omega_gamma = w[0] - w[1] + w[2] - w[3];  // (2.19) w_G
  in.omega_gamma = p.gyro_sign == GyroSign::kEquation2_20 ? omega_gamma : -omega_gamma;
  return in;
}

RigidBodyCoefficients::RigidBodyCoefficients(const VehicleParams& p)
    : g(p.gravity_mps2),
      inv_m(1.0 / p.mass_kg),
      a_phi((p.Iyy_kgm2 - p.Izz_kgm2) / p.Ixx_kgm2),
      a_theta((p.Izz_kgm2 - p.Ixx_kgm2) / p.Iyy_kgm2),
      a_psi((p.Ixx_kgm2 - p.Iyy_kgm2) / p.Izz_kgm2),
      gyro_phi(p.Ir_kgm2 / p.Ixx_kgm2),
      gyro_theta(p.Ir_kgm2 / p.Iyy_kgm2),
      inv_Ixx(1.0 / p.Ixx_kgm2),
      inv_Iyy(1.0 / p.Iyy_kgm2),
      inv_Izz(1.0 / p.Izz_kgm2) {}

namespace detail {
void sinCos2Apart(double a0, double a1, const TrigTable& table, double& sin0, double& cos0,
                  double& sin1, double& cos1) {
  sinCos(a0, table, sin0, cos0);
  sinCos(a1, table, sin1, cos1);
}

static_assert(QUADTRACK_TRIG_TABLE_CELLS == kTrigCells &&
                  QUADTRACK_TRIG_TABLE_CELLS_PER_RAD == kTrigCellsPerRad,
              "core/CMakeLists.txt generates the table with other constants than dynamics.h's");
constinit const TrigTable kTrigTable = {{QUADTRACK_TRIG_TABLE_ENTRIES}};
}  // namespace detail

State stateDerivative(const VehicleParams& p, const State& s, const PlantInput& in) {
  EulerTrig trig;
  trig.update(s);
  return stateDerivative(RigidBodyCoefficients(p), s, in, trig);
}

namespace {
/// Two doubles in one SSE2 register (GCC's vector extension): +, - and * act lane by lane, and
/// a double operand is broadcast, so the dopri:: formulas read the same for both.
typedef double Lanes2 __attribute__((vector_size(16)));
inline Lanes2 load2(const State& v, int i) {
  Lanes2 r;
  std::memcpy(&r, v.data() + i, sizeof r);
  return r;
}
inline void store2(State& v, int i, Lanes2 x) {
  std::memcpy(v.data() + i, &x, sizeof x);
}
}  // namespace

void QuadrotorOde::dopriStages(double /*t*/, double h, const State& y, const State& k1, State& ynew,
                               State& k7, State& err) const {
  using namespace dopri;
  const RigidBodyCoefficients& c = *coeffs;
  // The stage states y2..y6 and the stages k2..k6; k1 is given, ynew and k7 are the seventh.
  // Each stage formula runs on pairs of components (three pairs a half).
  State y2, y3, y4, y5, y6, k2, k3, k4, k5, k6;
  constexpr int kRot = ix::phi;  // the rotational half is s[6..11], the translational s[0..5]
  const auto stages = [&](int from, int to, auto derivative2, auto derivative3, auto derivative4,
                          auto derivative5, auto derivative6, auto derivative7) {
    const auto pairs = [&](auto formula) {
#pragma GCC unroll 3
      for (int i = from; i < to; i += 2)
        formula(i);
    };
    pairs([&](int i) { store2(y2, i, stage2(h, load2(y, i), load2(k1, i))); });
    derivative2();
    pairs([&](int i) { store2(y3, i, stage3(h, load2(y, i), load2(k1, i), load2(k2, i))); });
    derivative3();
    pairs([&](int i) {
      store2(y4, i, stage4(h, load2(y, i), load2(k1, i), load2(k2, i), load2(k3, i)));
    });
    derivative4();
    pairs([&](int i) {
      store2(y5, i, stage5(h, load2(y, i), load2(k1, i), load2(k2, i), load2(k3, i), load2(k4, i)));
    });
    derivative5();
    pairs([&](int i) {
      store2(y6, i,
             stage6(h, load2(y, i), load2(k1, i), load2(k2, i), load2(k3, i), load2(k4, i),
                    load2(k5, i)));
    });
    derivative6();
    pairs([&](int i) {
      store2(ynew, i,
             solution5(h, load2(y, i), load2(k1, i), load2(k3, i), load2(k4, i), load2(k5, i),
                       load2(k6, i)));
    });
    derivative7();
  };
  // 1. The rotational half: six stages of (2.20), no trigonometry.
  stages(
      kRot, 12, [&] { rotationalDerivative(c, y2, input, k2); },
      [&] { rotationalDerivative(c, y3, input, k3); },
      [&] { rotationalDerivative(c, y4, input, k4); },
      [&] { rotationalDerivative(c, y5, input, k5); },
      [&] { rotationalDerivative(c, y6, input, k6); },
      [&] { rotationalDerivative(c, ynew, input, k7); });
  // 2. The trigonometry of the six stage attitudes, independent of each other. EulerTrig's
  //    cache still serves an angle that did not move (a level yaw hold keeps psi).
  const detail::TrigTable& table = detail::trigTable();
  EulerTrig tr2 = *trig, tr3 = *trig, tr4 = *trig, tr5 = *trig, tr6 = *trig, tr7 = *trig;
  tr2.updateMoved(y2, table);
  tr3.updateMoved(y3, table);
  tr4.updateMoved(y4, table);
  tr5.updateMoved(y5, table);
  tr6.updateMoved(y6, table);
  tr7.updateMoved(ynew, table);
  // 3. The translational half of (2.22) at each stage, linear in that trigonometry.
  stages(
      0, kRot, [&] { translationalDerivative(c, y2, input, tr2, k2); },
      [&] { translationalDerivative(c, y3, input, tr3, k3); },
      [&] { translationalDerivative(c, y4, input, tr4, k4); },
      [&] { translationalDerivative(c, y5, input, tr5, k5); },
      [&] { translationalDerivative(c, y6, input, tr6, k6); },
      [&] { translationalDerivative(c, ynew, input, tr7, k7); });
  // 4. The error estimate of all twelve, and the cache left at the solution's attitude.
  for (int i = 0; i < 12; i += 2)
    store2(err, i,
           errorEstimate(h, load2(k1, i), load2(k3, i), load2(k4, i), load2(k5, i), load2(k6, i),
                         load2(k7, i)));
  *trig = tr7;
}

bool isFiniteState(const State& s) {
  // One vector comparison: NaN compares false, inf is not below 1e6.
  return (s.array().abs() < 1e6).all();
}

}  // namespace quadtrack
