// lanes.h first, before plant.h: its pragma must precede every template that a kernel
// instantiates with Lanes4 (integrator.h comes in through plant.h).
#include "lanes.h"

#include "quadtrack/plant.h"

#include <algorithm>
#include <utility>

#include "quadtrack/integrator.h"

namespace quadtrack {

PlantState ExtendedQuadrotorOde::operator()(double t, const PlantState& z) const {
  const State s = z.head<12>();
  const Vec4 omega = z.tail<4>();
  // 1. The rotors produce U1..U4 and w_G from their actual speeds (mixer (2.12)/(2.14)).
  const PlantInput in = makePlantInput(*plant, omega);
  // 2. The rigid body of (2.24), exactly as the ideal plant.
  State ds = stateDerivative(*coeffs, s, in, *trig);
  // 3. Drag against the air (docs/model.md §13.2): the wind is the held part plus the gusts.
  if (plant->hasDrag()) addDrag(t, s, *trig, ds);
  // 4. Rotor lag (docs/model.md §13.1).
  PlantState dz;
  dz.head<12>() = ds;
  dz.tail<4>() = rotorSpeedDerivative(*plant, omega_cmd, omega);
  return dz;
}

namespace {
using lanes::Lanes4;
using lanes::load;
using lanes::store;

/// A Dormand-Prince attempt on one part of the state: the step's start y, the stage states
/// y2..y6 and the solution (ys[0..5]), and the stages k1..k7 (k[0..6]; k1 is given).
template <class V>
struct Stages {
  V y, ys[6], k[7];
};

/// Stage formula s (0: y2 ... 4: y6, 5: the solution) on the lanes of v's components from i.
template <class L, class V>
[[gnu::always_inline]] inline void stageFormula(int s, int i, double h, Stages<V>& v) {
  using namespace dopri;
  const auto at = [&](const V& x) __attribute__((always_inline)) {
    return load<L>(x, i);
  };
  const V* k = v.k;
  L r;
  switch (s) {
    case 0:
      r = stage2(h, at(v.y), at(k[0]));
      break;
    case 1:
      r = stage3(h, at(v.y), at(k[0]), at(k[1]));
      break;
    case 2:
      r = stage4(h, at(v.y), at(k[0]), at(k[1]), at(k[2]));
      break;
    case 3:
      r = stage5(h, at(v.y), at(k[0]), at(k[1]), at(k[2]), at(k[3]));
      break;
    case 4:
      r = stage6(h, at(v.y), at(k[0]), at(k[1]), at(k[2]), at(k[3]), at(k[4]));
      break;
    default:
      r = solution5(h, at(v.y), at(k[0]), at(k[2]), at(k[3]), at(k[4]), at(k[5]));
      break;
  }
  store(v.ys[s], i, r);
}

/// The body of ExtendedQuadrotorOde::dopriStages, inlined into one function per instruction set.
/// The integrator's own order: each stage's formula on all sixteen components, four lanes at a
/// time, then the right-hand side there, inlined, on the rigid body's twelve and the rotors'
/// four kept apart (no copies into and out of a 16-vector at each stage). Staged by the model's
/// structure instead (the rotors' six stages first, then the rotation, the six attitudes'
/// sin/cos, the translation), as the ideal plant's kernel is, the same bits took 1.1x as long:
/// this model's evaluations are bound by throughput, not by their chain, and the staged order
/// keeps more state live.
[[gnu::always_inline]] inline void extendedStagesKernel(const ExtendedQuadrotorOde& ode, double t,
                                                        double h, const PlantState& z,
                                                        const PlantState& k1, PlantState& znew,
                                                        PlantState& k7, PlantState& err) {
  using namespace dopri;
  const RigidBodyCoefficients& c = *ode.coeffs;
  const VehicleParams& pv = *ode.plant;
  Stages<State> body;  // x1..x12 of (2.24): translation s[0..5], rotation s[6..11]
  Stages<Vec4> rotors;
  body.y = z.head<12>();
  body.k[0] = k1.head<12>();
  rotors.y = z.tail<4>();
  rotors.k[0] = k1.tail<4>();
  const detail::TrigTable& table = detail::trigTable();
  const double ts[6] = {t + c2 * h, t + c3 * h, t + c4 * h, t + c5 * h, t + h, t + h};
  const bool drag = pv.hasDrag();
  EulerTrig tr = *ode.trig;  // as the plain loop's: each stage's attitude in turn
#pragma GCC unroll 6
  for (int s = 0; s < 6; ++s) {
    for (int i = 0; i < 12; i += 4)
      stageFormula<Lanes4>(s, i, h, body);
    stageFormula<Lanes4>(s, 0, h, rotors);
    rotors.k[s + 1] = rotorSpeedDerivative(pv, ode.omega_cmd, rotors.ys[s]);
    const PlantInput in = makePlantInput(pv, rotors.ys[s]);
    rotationalDerivative(c, body.ys[s], in, body.k[s + 1]);
    tr.updateMoved(body.ys[s], table);
    translationalDerivative(c, body.ys[s], in, tr, body.k[s + 1]);
    if (drag) ode.addDrag(ts[s], body.ys[s], tr, body.k[s + 1]);
  }
  // The error estimate of all sixteen, the outputs, and the cache left at the solution.
  const auto error = [&](const auto& part, auto& out, int i) __attribute__((always_inline)) {
    const auto& k = part.k;
    store(out, i,
          errorEstimate(h, load<Lanes4>(k[0], i), load<Lanes4>(k[2], i), load<Lanes4>(k[3], i),
                        load<Lanes4>(k[4], i), load<Lanes4>(k[5], i), load<Lanes4>(k[6], i)));
  };
  State err_body;
  Vec4 err_rotors;
  for (int i = 0; i < 12; i += 4)
    error(body, err_body, i);
  error(rotors, err_rotors, 0);
  znew << body.ys[5], rotors.ys[5];
  k7 << body.k[6], rotors.k[6];
  err << err_body, err_rotors;
  *ode.trig = tr;
}

[[gnu::flatten]] void extendedStagesBaseline(const ExtendedQuadrotorOde& ode, double t, double h,
                                             const PlantState& z, const PlantState& k1,
                                             PlantState& znew, PlantState& k7, PlantState& err) {
  extendedStagesKernel(ode, t, h, z, k1, znew, k7, err);
}

#if QUADTRACK_KERNEL_AVX2
// AVX2 without FMA, as the ideal plant's kernel (dynamics.cpp): the same bits.
[[gnu::flatten, gnu::target("avx2")]] void extendedStagesAvx2(
    const ExtendedQuadrotorOde& ode, double t, double h, const PlantState& z, const PlantState& k1,
    PlantState& znew, PlantState& k7, PlantState& err) {
  extendedStagesKernel(ode, t, h, z, k1, znew, k7, err);
}
#endif
}  // namespace

void ExtendedQuadrotorOde::dopriStages(double t, double h, const PlantState& z,
                                       const PlantState& k1, PlantState& znew, PlantState& k7,
                                       PlantState& err) const {
#if QUADTRACK_KERNEL_AVX2
  if (kernelIsa() == KernelIsa::kAvx2) return extendedStagesAvx2(*this, t, h, z, k1, znew, k7, err);
#endif
  extendedStagesBaseline(*this, t, h, z, k1, znew, k7, err);
}

}  // namespace quadtrack
