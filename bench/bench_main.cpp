// quadtrack_bench: speed figures of the core, printed (not asserted).
//   - the mpc-circle preset (40 s): wall time of the simulation loop without I/O, real-time
//     factor, integrator steps per second;
//   - the MPC sample (both E-SSPC subsystems + reference angles): p50 / p99 / max;
//   - the fast path against a fresh build-and-solve of (4.13) for the same instance.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <numeric>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"
#include "quadtrack/tuning.h"

using namespace quadtrack;
using Clock = std::chrono::steady_clock;

namespace {
double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5));
  return v[i];
}
}  // namespace

int main(int argc, char** argv) {
  const std::string name = argc > 1 ? argv[1] : "mpc-circle";
  const int repeats = argc > 2 ? std::max(1, std::atoi(argv[2])) : 20;
  const auto sc = preset(name);
  if (!sc) {
    std::fprintf(stderr, "quadtrack_bench: unknown preset '%s'\n", name.c_str());
    return 2;
  }
  std::printf("QuadTrack core benchmark: preset %s, %.0f s simulated, %d runs\n", name.c_str(),
              sc->duration_s, repeats);

  std::vector<double> wall_ms, mpc_ns;
  long steps = 0, evals = 0;
  for (int r = 0; r < repeats; ++r) {
    Simulation sim(*sc);
    const auto t0 = Clock::now();
    sim.run();
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    wall_ms.push_back(ms);
    mpc_ns.insert(mpc_ns.end(), sim.mpcSolveNs().begin(), sim.mpcSolveNs().end());
    steps = sim.integratorStats().steps;
    evals = sim.integratorStats().evaluations;
  }
  const double med = percentile(wall_ms, 0.5),
               best = *std::min_element(wall_ms.begin(), wall_ms.end());
  std::printf("\nwhole run (simulation loop, no file I/O)\n");
  std::printf("  wall time        median %8.2f ms   best %8.2f ms   worst %8.2f ms\n", med, best,
              *std::max_element(wall_ms.begin(), wall_ms.end()));
  std::printf("  real-time factor median %8.0f x     best %8.0f x\n", sc->duration_s / (med * 1e-3),
              sc->duration_s / (best * 1e-3));
  std::printf("  integrator       %ld accepted steps, %ld evaluations per run\n", steps, evals);
  std::printf("  RK45 steps/s     median %8.3g\n", steps / (med * 1e-3));

  if (!mpc_ns.empty()) {
    std::printf("\nMPC sample (z + x-y E-SSPC, reference angles), %zu samples\n", mpc_ns.size());
    std::printf("  p50 %7.2f us   p99 %7.2f us   max %7.2f us\n", percentile(mpc_ns, 0.5) * 1e-3,
                percentile(mpc_ns, 0.99) * 1e-3,
                *std::max_element(mpc_ns.begin(), mpc_ns.end()) * 1e-3);

    // The x-y subsystem alone: precomputed fast path vs building H and solving each time.
    Simulation sim(*sc);
    const Esspc<4, 2>& xy = sim.mpcController().xySubsystem();
    std::mt19937 rng(42);
    std::uniform_real_distribution<double> u(-1, 1);
    const int n = 20000;
    std::vector<Eigen::Vector4d> xs(n);
    for (auto& x : xs)
      x = Eigen::Vector4d(u(rng), u(rng), u(rng), u(rng));
    double sink = 0;
    auto t0 = Clock::now();
    for (int i = 0; i < n; ++i)
      sink += xy.firstMove(0.98 + 0.01 * u(rng), xs[i])[0];
    const double fast_ns = std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / n;
    const Eigen::VectorXd Xr = Eigen::VectorXd::Zero(4 * xy.hp()),
                          Ur = Eigen::VectorXd::Zero(xy.moves());
    const int m = 2000;
    t0 = Clock::now();
    for (int i = 0; i < m; ++i)
      sink += xy.solvePlain(0.98, xs[i], Xr, Ur, Eigen::Vector4d::Zero())[0];
    const double plain_ns = std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / m;
    std::printf("\nx-y E-SSPC first move, hp = %d, hc = %d (%d moves)\n", xy.hp(), xy.hc(),
                xy.moves());
    std::printf("  precomputed fast path %8.3f us   fresh build + LU solve %8.2f us   (%.0fx)\n",
                fast_ns * 1e-3, plain_ns * 1e-3, plain_ns / fast_ns);
    if (sink == 12345.678) std::printf(" ");  // keep the loops from being optimised away
  }

  // Automatic tuning: 30 particles x 40 iterations on the 40 s circle, the 15 E-SSPC weights on
  // log scales two decades either side of the published values, cost SSE (5.1) of x, y, z.
  if (sc->controller == ControllerType::kMpc) {
    TuneSpec spec;
    const std::vector<std::string> paths = {
        "mpc.Q_z[0]",  "mpc.Q_z[1]",  "mpc.R_z",     "mpc.G_z[0]",  "mpc.G_z[1]",
        "mpc.Q_xy[0]", "mpc.Q_xy[1]", "mpc.Q_xy[2]", "mpc.Q_xy[3]", "mpc.R_xy[0]",
        "mpc.R_xy[1]", "mpc.G_xy[0]", "mpc.G_xy[1]", "mpc.G_xy[2]", "mpc.G_xy[3]"};
    const std::vector<double> now = paramValues(*sc, [&] {
      std::vector<TunableParam> ps;
      for (const auto& p : paths)
        ps.push_back({p, 0, 1, false, false});
      return ps;
    }());
    for (std::size_t i = 0; i < paths.size(); ++i)
      spec.params.push_back({paths[i], now[i] / 100, now[i] * 100, true, false});
    spec.cost.kind = CostKind::kSse;
    spec.cost.axes = {"x", "y", "z"};
    spec.pso.swarm = 30;
    spec.pso.iterations = 40;
    const auto t0 = Clock::now();
    const TuneResult r = tune(*sc, spec);
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    std::printf("\nPSO tuning, %d particles x %d iterations, %zu weights, %u threads\n",
                spec.pso.swarm, spec.pso.iterations, spec.params.size(),
                std::max(1u, std::thread::hardware_concurrency()));
    std::printf("  %ld runs in %.1f s (goal < 60 s); SSE %.4g -> %.4g (-%.1f %%), %ld penalised\n",
                r.evaluations, s, r.initial_cost, r.best_cost,
                100 * (1 - r.best_cost / r.initial_cost), r.penalised);
  }
  return 0;
}
