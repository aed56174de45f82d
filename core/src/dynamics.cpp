#include "quadtrack/dynamics.h"
// First: its pragma must precede every template that a kernel instantiates with Lanes4.
#include "lanes.h"

#include <atomic>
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
using lanes::Lanes2;
using lanes::Lanes4;
using lanes::load;
using lanes::store;

/// The body of QuadrotorOde::dopriStages, inlined into one function per instruction set below.
[[gnu::always_inline]] inline void dopriStagesKernel(const QuadrotorOde& ode, double h,
                                                     const State& y, const State& k1, State& ynew,
                                                     State& k7, State& err) {
  using namespace dopri;
  const RigidBodyCoefficients& c = *ode.coeffs;
  const PlantInput& input = ode.input;
  EulerTrig* const trig = ode.trig;
  // The stage states y2..y6 and the stages k2..k6; k1 is given, ynew and k7 are the seventh.
  State y2, y3, y4, y5, y6, k2, k3, k4, k5, k6;
  constexpr int kRot = ix::phi;  // the rotational half is s[6..11], the translational s[0..5]
  // A lambda is a function of its own, compiled for the baseline: always_inline puts these into
  // each kernel (without it GCC called the baseline's `stages` from the AVX2 kernel).
  const auto stages = [&](int from, auto derivative2, auto derivative3, auto derivative4,
                          auto derivative5, auto derivative6, auto derivative7)
      __attribute__((always_inline)) {
    // A stage formula on the six components of a half from `from`: four lanes, then two.
    // `at(v)` reads v's components of the group, `put(v, x)` writes them.
    const auto groups = [&](auto formula) __attribute__((always_inline)) {
      const auto group = [&](int i, auto lanes) __attribute__((always_inline)) {
        using L = decltype(lanes);
        formula(
            [&](const State& v) __attribute__((always_inline)) { return load<L>(v, i); },
            [&](State & v, L x) __attribute__((always_inline)) { store(v, i, x); });
      };
      group(from, Lanes4{});
      group(from + 4, Lanes2{});
    };
    groups([&](auto at, auto put) { put(y2, stage2(h, at(y), at(k1))); });
    derivative2();
    groups([&](auto at, auto put) { put(y3, stage3(h, at(y), at(k1), at(k2))); });
    derivative3();
    groups([&](auto at, auto put) { put(y4, stage4(h, at(y), at(k1), at(k2), at(k3))); });
    derivative4();
    groups([&](auto at, auto put) { put(y5, stage5(h, at(y), at(k1), at(k2), at(k3), at(k4))); });
    derivative5();
    groups([&](auto at, auto put) {
      put(y6, stage6(h, at(y), at(k1), at(k2), at(k3), at(k4), at(k5)));
    });
    derivative6();
    groups([&](auto at, auto put) {
      put(ynew, solution5(h, at(y), at(k1), at(k3), at(k4), at(k5), at(k6)));
    });
    derivative7();
  };
  // 1. The rotational half: six stages of (2.20), no trigonometry.
  stages(
      kRot, [&] { rotationalDerivative(c, y2, input, k2); },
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
      0, [&] { translationalDerivative(c, y2, input, tr2, k2); },
      [&] { translationalDerivative(c, y3, input, tr3, k3); },
      [&] { translationalDerivative(c, y4, input, tr4, k4); },
      [&] { translationalDerivative(c, y5, input, tr5, k5); },
      [&] { translationalDerivative(c, y6, input, tr6, k6); },
      [&] { translationalDerivative(c, ynew, input, tr7, k7); });
  // 4. The error estimate of all twelve, and the cache left at the solution's attitude.
  for (int i = 0; i < 12; i += 4)
    store(err, i,
          errorEstimate(h, load<Lanes4>(k1, i), load<Lanes4>(k3, i), load<Lanes4>(k4, i),
                        load<Lanes4>(k5, i), load<Lanes4>(k6, i), load<Lanes4>(k7, i)));
  *trig = tr7;
}

// Every call inside the kernel is inlined (flatten), so that the whole kernel is compiled for
// the function's instruction set.
[[gnu::flatten]] void dopriStagesBaseline(const QuadrotorOde& ode, double h, const State& y,
                                          const State& k1, State& ynew, State& k7, State& err) {
  dopriStagesKernel(ode, h, y, k1, ynew, k7, err);
}

#if QUADTRACK_KERNEL_AVX2
// AVX2 without FMA: the same operations in the same order as the baseline, four lanes to a
// register and in VEX's three-operand form (fewer register copies): ~1 700 instructions
// instead of ~2 250 (GCC 12), 0.85-0.98 of the baseline's loop time (docs/performance.md). A fused
// multiply-add rounds once where a multiplication and an addition round twice, so "fma" must
// never join this target list: the bits would then depend on the machine.
[[gnu::flatten, gnu::target("avx2")]] void dopriStagesAvx2(const QuadrotorOde& ode, double h,
                                                           const State& y, const State& k1,
                                                           State& ynew, State& k7, State& err) {
  dopriStagesKernel(ode, h, y, k1, ynew, k7, err);
}
#endif

bool cpuHas(KernelIsa isa) {
  switch (isa) {
    case KernelIsa::kBaseline:
      return true;
    case KernelIsa::kAvx2:
#if QUADTRACK_KERNEL_AVX2
      __builtin_cpu_init();
      return __builtin_cpu_supports("avx2");
#else
      return false;
#endif
  }
  return false;
}

std::atomic<KernelIsa>& selectedIsa() {
  static std::atomic<KernelIsa> isa{cpuHas(KernelIsa::kAvx2) ? KernelIsa::kAvx2
                                                             : KernelIsa::kBaseline};
  return isa;
}
}  // namespace

const char* toString(KernelIsa isa) {
  return isa == KernelIsa::kAvx2 ? "avx2" : "baseline";
}

bool kernelIsaAvailable(KernelIsa isa) {
  return cpuHas(isa);
}

KernelIsa kernelIsa() {
  return selectedIsa().load(std::memory_order_relaxed);
}

bool setKernelIsa(KernelIsa isa) {
  if (!cpuHas(isa)) return false;
  selectedIsa().store(isa, std::memory_order_relaxed);
  return true;
}

void QuadrotorOde::dopriStages(double /*t*/, double h, const State& y, const State& k1, State& ynew,
                               State& k7, State& err) const {
#if QUADTRACK_KERNEL_AVX2
  if (kernelIsa() == KernelIsa::kAvx2) return dopriStagesAvx2(*this, h, y, k1, ynew, k7, err);
#endif
  dopriStagesBaseline(*this, h, y, k1, ynew, k7, err);
}

bool isFiniteState(const State& s) {
  // |x| < 1e6 for all twelve: NaN compares false, inf is not below 1e6.
#if defined(__SSE2__)
  // Six two-lane comparisons and one branch (Eigen's all() tests and branches per element:
  // twelve branches on every tick's divergence check).
  const __m128d abs_mask = _mm_castsi128_pd(_mm_set1_epi64x(0x7fffffffffffffff));
  const __m128d limit = _mm_set1_pd(1e6);
  __m128d ok = _mm_cmplt_pd(_mm_and_pd(_mm_loadu_pd(s.data()), abs_mask), limit);
  for (int i = 2; i < 12; i += 2)
    ok = _mm_and_pd(ok, _mm_cmplt_pd(_mm_and_pd(_mm_loadu_pd(s.data() + i), abs_mask), limit));
  return _mm_movemask_pd(ok) == 3;
#else
  return (s.array().abs() < 1e6).all();
#endif
}

}  // namespace quadtrack
