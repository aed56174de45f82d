// quadtrack_micro_bench: the kernels of the loop one at a time (Google Benchmark): the
// right-hand side of (2.24), one 1 ms Dormand-Prince interval (of the ideal plant and of the
// extended one, per kernel), the E-SSPC first move, one CSV row and one cell (the shortest form
// against to_chars), and a batch of the work pool. Figures are printed, nothing is asserted.
#include <benchmark/benchmark.h>

#include <atomic>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "quadtrack/dynamics.h"
#include "quadtrack/integrator.h"
#include "quadtrack/output.h"
#include "quadtrack/plant.h"
#include "quadtrack/scenario.h"
#include "quadtrack/shortest_double.h"
#include "quadtrack/simulation.h"
#include "quadtrack/work_pool.h"

using namespace quadtrack;

namespace {
/// A state near hover with small angles and rates (angles vary per call, so that the trig
/// cache of EulerTrig does not hit: every evaluation pays its sin/cos, as inside a step).
State nearHover(double k) {
  State s = State::Zero();
  s[ix::z] = 3;
  s[ix::phi] = 0.01 * std::sin(k);
  s[ix::theta] = 0.02 * std::cos(k);
  s[ix::psi] = 0.005 * k;
  s[ix::dphi] = 0.1;
  return s;
}

/// The kernel named by the benchmark's argument (0 = baseline, 1 = AVX2, KernelIsa), selected
/// for the benchmark's lifetime and labelled; skipped where it is not available. The kernel in
/// use before is put back at the end.
struct KernelFromArgument {
  explicit KernelFromArgument(benchmark::State& st) {
    const KernelIsa isa = st.range(0) ? KernelIsa::kAvx2 : KernelIsa::kBaseline;
    available = setKernelIsa(isa);
    if (!available) {
      st.SkipWithError("this CPU or build has no AVX2 kernel");
      return;
    }
    st.SetLabel(toString(isa));
  }
  ~KernelFromArgument() { setKernelIsa(in_use); }
  KernelIsa in_use = kernelIsa();
  bool available = false;
};
}  // namespace

static void RightHandSide(benchmark::State& st) {
  const VehicleParams vp;
  const RigidBodyCoefficients c(vp);
  const PlantInput in = makePlantInput(vp, Vec4::Constant(vp.hoverSpeed() * 1.001));
  EulerTrig trig;
  double k = 0;
  for (auto _ : st) {
    State s = nearHover(k += 1e-3);
    benchmark::DoNotOptimize(stateDerivative(c, s, in, trig));
  }
}
BENCHMARK(RightHandSide);

/// Argument: the kernel (KernelFromArgument).
static void DormandPrinceOneMillisecond(benchmark::State& st) {
  const KernelFromArgument kernel(st);
  if (!kernel.available) return;
  const VehicleParams vp;
  const RigidBodyCoefficients c(vp);
  EulerTrig trig;
  DormandPrince45<12> dp;
  State y = nearHover(0);
  double t = 0;
  for (auto _ : st) {
    const QuadrotorOde f{&c, makePlantInput(vp, Vec4::Constant(vp.hoverSpeed())), &trig};
    benchmark::DoNotOptimize(dp.integrate(f, t, t + 1e-3, y));
    t += 1e-3;
  }
  st.counters["evaluations/interval"] =
      static_cast<double>(dp.stats().evaluations) / static_cast<double>(st.iterations());
}
BENCHMARK(DormandPrinceOneMillisecond)->Arg(0)->Arg(1);

/// The same interval of the extended plant (docs/model.md §13: rotor lag with a rate bound,
/// drag, a held wind; 16 states), per kernel.
static void ExtendedPlantOneMillisecond(benchmark::State& st) {
  const KernelFromArgument kernel(st);
  if (!kernel.available) return;
  VehicleParams vp;
  vp.motor_time_constant_s = 0.03;
  vp.rotor_accel_limit_radps2 = 5000;
  vp.drag_Nspm = {0.2, 0.2, 0.3};
  const RigidBodyCoefficients c(vp);
  EulerTrig trig;
  DormandPrince45<16> dp;
  PlantState z;
  z << nearHover(0), Vec4::Constant(vp.hoverSpeed());
  double t = 0;
  for (auto _ : st) {
    // The command alternates about hover, so that the rotors always lag behind it.
    const Vec4 w_cmd = Vec4::Constant(vp.hoverSpeed() * (1 + 0.01 * std::sin(1e3 * t)));
    const ExtendedQuadrotorOde f{&c, &vp, w_cmd, Eigen::Vector3d(1, 0.5, 0), nullptr, &trig};
    benchmark::DoNotOptimize(dp.integrate(f, t, t + 1e-3, z));
    t += 1e-3;
  }
  st.counters["evaluations/interval"] =
      static_cast<double>(dp.stats().evaluations) / static_cast<double>(st.iterations());
}
BENCHMARK(ExtendedPlantOneMillisecond)->Arg(0)->Arg(1);

static void EsspcFirstMove(benchmark::State& st) {
  const Scenario sc = *preset("mpc-circle");
  Simulation sim(sc);
  const Esspc<4, 2>& xy = sim.mpcController().xySubsystem();
  Eigen::Vector4d x(0.1, -0.2, 0.05, 0.01);
  for (auto _ : st) {
    x[0] += 1e-9;
    benchmark::DoNotOptimize(xy.firstMove(0.98, x));
  }
}
BENCHMARK(EsspcFirstMove);

namespace {
/// The rows of a 2 s circle (log interval 0.01 s), in order.
std::vector<Sample> circleRows() {
  Scenario sc = *preset("mpc-circle");
  sc.duration_s = 2;
  Simulation sim(sc);
  sim.run();
  return sim.log();
}
/// Appends the rows one after the other with `append(out, row)`, the output cleared at 1 MB.
template <class Append>
void csvRows(benchmark::State& st, Append&& append) {
  const std::vector<Sample> log = circleRows();
  std::string out;
  out.reserve(1u << 20);
  std::size_t i = 0;
  for (auto _ : st) {
    append(out, log[i++ % log.size()]);
    if (out.size() >= (1u << 20)) out.clear();
  }
  st.SetBytesProcessed(static_cast<std::int64_t>(st.iterations()) * 510);
}
}  // namespace

/// One row, every cell formatted.
static void CsvRow(benchmark::State& st) {
  csvRows(st, [](std::string& out, const Sample& s) { appendCsvRow(out, s); });
}
BENCHMARK(CsvRow);

/// The rows in order through the writer the headless run uses (a repeated value's text copied).
static void CsvRowWriterInOrder(benchmark::State& st) {
  CsvRowWriter rows;
  csvRows(st, [&](std::string& out, const Sample& s) { rows.append(out, s); });
}
BENCHMARK(CsvRowWriterInOrder);

namespace {
/// The doubles of a 2 s circle's rows, in file order (what the CSV writer formats).
std::vector<double> rowValues() {
  std::vector<double> v;
  for (const Sample& s : circleRows()) {
    v.push_back(s.t);
    for (int i = 0; i < 12; ++i)
      v.push_back(s.s[i]);
    for (int i = 0; i < 3; ++i) {
      v.push_back(s.pos_ref[i]);
      v.push_back(s.euler_ref[i]);
    }
    for (int i = 0; i < 4; ++i) {
      v.push_back(s.omega[i]);
      v.push_back(s.U[i]);
    }
  }
  return v;
}
}  // namespace

/// One CSV cell: the writer's shortest form (writeShortest) against libstdc++'s to_chars, which
/// it replaced with the same bytes (tests/test_shortest_double.cpp).
static void CsvCellWriteShortest(benchmark::State& st) {
  const std::vector<double> v = rowValues();
  char buf[kShortestDoubleMaxChars];
  std::size_t i = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(writeShortest(buf, v[i]));
    benchmark::ClobberMemory();
    if (++i == v.size()) i = 0;
  }
}
BENCHMARK(CsvCellWriteShortest);

static void CsvCellToChars(benchmark::State& st) {
  const std::vector<double> v = rowValues();
  char buf[kShortestDoubleMaxChars];
  std::size_t i = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(std::to_chars(buf, buf + sizeof buf, v[i]).ptr);
    benchmark::ClobberMemory();
    if (++i == v.size()) i = 0;
  }
}
BENCHMARK(CsvCellToChars);

static void WorkPoolBatchOf30(benchmark::State& st) {
  // What a swarm iteration pays to hand out its 30 candidates (the jobs are empty).
  std::atomic<int> sink{0};
  for (auto _ : st)
    WorkPool::shared().run(
        30, [&](int i, int) { sink += i; }, 2);
}
BENCHMARK(WorkPoolBatchOf30);

BENCHMARK_MAIN();
