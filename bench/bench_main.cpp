// quadtrack_bench: speed figures of the core, printed (not asserted).
//   - the mpc-circle preset (40 s): wall time of the simulation loop without I/O, real-time
//     factor, integrator steps per second;
//   - the MPC sample (both E-SSPC subsystems + reference angles): p50 / p99 / max;
//   - the fast path against a fresh build-and-solve of (4.13) for the same instance.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <numeric>
#include <random>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "quadtrack/comparison.h"
#include "quadtrack/csv_stream.h"
#include "quadtrack/dynamics.h"
#include "quadtrack/learning.h"
#include "quadtrack/metrics.h"
#include "quadtrack/output.h"
#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"
#include "quadtrack/tuning.h"

using namespace quadtrack;
using Clock = std::chrono::steady_clock;

namespace {
extern "C" char** environ;

/// Wall time [ms] of one run of the quadtrack binary with these arguments (output discarded).
double processMs(const std::vector<std::string>& args) {
  std::vector<std::string> all = {QUADTRACK_BINARY};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : all)
    argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
  const auto t0 = Clock::now();
  pid_t pid = 0;
  if (posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ) != 0) return -1;
  int status = 0;
  waitpid(pid, &status, 0);
  posix_spawn_file_actions_destroy(&fa);
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5));
  return v[i];
}
}  // namespace

/// The reference loop's own right-hand side of (2.24): a pinned copy written the plain way
/// (libm's sin and cos of the three angles, every evaluation), so that the yardstick stays
/// where it is when the core's kernels get faster.
State pinnedDerivative(const RigidBodyCoefficients& c, const State& s, const PlantInput& in) {
  const double cf = std::cos(s[ix::phi]), sf = std::sin(s[ix::phi]);
  const double ct = std::cos(s[ix::theta]), st = std::sin(s[ix::theta]);
  const double cp = std::cos(s[ix::psi]), sp = std::sin(s[ix::psi]);
  const double a = in.U[0] * c.inv_m;
  const double p = s[ix::dphi], q = s[ix::dtheta], r = s[ix::dpsi];
  State ds;
  ds << s[ix::vx], (cf * st * cp + sp * sf) * a, s[ix::vy], (cf * st * sp - cp * sf) * a, s[ix::vz],
      -c.g + cf * ct * a, p,
      q * r * c.a_phi - c.gyro_phi * q * in.omega_gamma + in.U[1] * c.inv_Ixx, q,
      p * r * c.a_theta + c.gyro_theta * p * in.omega_gamma + in.U[2] * c.inv_Iyy, r,
      p * q * c.a_psi + in.U[3] * c.inv_Izz;
  return ds;
}

/// The bench's own reference loop [ms], so that the loop's cost reads as a ratio that does not
/// move with the machine's load: plain fixed-step RK4 at 1 ms over `duration_s` of the same
/// right-hand side (the held input changes every step, as the controllers' would), no
/// controller, no logging. 4 evaluations per millisecond against the loop's 7. Its right-hand
/// side is a pinned plain copy (pinnedDerivative), not the core's kernel. `sink` keeps the
/// result alive.
double referenceLoopMs(const VehicleParams& vp, double duration_s, double& sink) {
  const RigidBodyCoefficients coeffs(vp);
  const long n = std::lround(duration_s / 1e-3);
  State y = State::Zero();
  const auto t0 = Clock::now();
  for (long k = 0; k < n; ++k) {
    // A small varying command about hover (a new input at every step).
    const double w = vp.hoverSpeed() * (1 + 1e-3 * std::sin(1e-3 * static_cast<double>(k)));
    const PlantInput in = makePlantInput(vp, Vec4(w, w * 1.0001, w, w * 0.9999));
    const auto f = [&](const State& s) { return pinnedDerivative(coeffs, s, in); };
    const double h = 1e-3;
    const State k1 = f(y), k2 = f(y + h / 2 * k1), k3 = f(y + h / 2 * k2), k4 = f(y + h * k3);
    y += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  sink += y[ix::z];
  return ms;
}

/// Discards the samples of a run (the loop's cost without memory growth).
struct NullSink final : SampleSink {
  long rows = 0;
  void logged(const Sample&) override { ++rows; }
  void metric(const Sample&) override {}
};

/// Median wall time [ms] of building and of running a scenario (streamed into a NullSink).
struct RunCost {
  double build_ms, run_ms;
  long rows;
  RunStatus status;
};
RunCost runCost(const Scenario& sc, int repeats) {
  std::vector<double> build, run;
  RunCost c{};
  for (int r = 0; r < repeats; ++r) {
    NullSink sink;
    const auto t0 = Clock::now();
    Simulation sim(sc, &sink);
    const auto t1 = Clock::now();
    c.status = sim.run();
    const auto t2 = Clock::now();
    build.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    run.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
    c.rows = sink.rows;
  }
  c.build_ms = percentile(build, 0.5);
  c.run_ms = percentile(run, 0.5);
  return c;
}

/// --scaling: how the cost grows with the duration, the horizon (with its set-up cost), the
/// MPC sample time and the log interval, on the circle.
int scaling() {
  const Scenario base = *preset("mpc-circle");
  std::printf("QuadTrack scaling (mpc-circle; medians of 3; the run streamed, nothing kept)\n");
  std::printf("\nduration [s]   run [ms]   per simulated s [ms]\n");
  for (double d : {10.0, 20.0, 40.0, 80.0, 160.0, 320.0, 640.0}) {
    Scenario sc = base;
    sc.duration_s = d;
    const RunCost c = runCost(sc, 3);
    std::printf("%12.0f %10.1f %14.3f\n", d, c.run_ms, c.run_ms / d);
  }
  std::printf("\nhp = hc   set-up [ms]   run of 40 s [ms]   status\n");
  for (int h : {6, 12, 18, 36, 72, 144}) {
    const Scenario sc =
        applyOverrides(base, {"mpc.hp=" + std::to_string(h), "mpc.hc=" + std::to_string(h)});
    const RunCost c = runCost(sc, 3);
    std::printf("%7d %13.3f %18.1f   %s\n", h, c.build_ms, c.run_ms, toString(c.status));
  }
  std::printf("\nMPC dt [s]   run of 40 s [ms]   status\n");
  for (const char* dt : {"0.05", "0.1", "0.2", "0.4"}) {
    const Scenario sc = applyOverride(base, std::string("mpc.dt=") + dt);
    const RunCost c = runCost(sc, 3);
    std::printf("%10s %18.1f   %s\n", dt, c.run_ms, toString(c.status));
  }
  std::printf(
      "\nlog interval [s]   rows   run of 40 s [ms]   (+ CSV formatting of the rows [ms])\n");
  for (const char* li : {"0.1", "0.01", "0.001"}) {
    const Scenario sc = applyOverride(base, std::string("log_interval=") + li);
    const RunCost c = runCost(sc, 3);
    // The rows' formatting as the headless run does it: into a reused buffer, after a pass
    // that warms it (a single cold pass also timed the buffer's fresh pages and the first
    // touches: 1.6 us a row at 0.01 s), median of 5.
    Simulation sim(sc);
    sim.run();
    std::string out;
    out.reserve(1u << 20);  // a batch's text: reused
    std::vector<double> passes;
    for (int pass = 0; pass < 6; ++pass) {
      CsvRowWriter rows;
      const auto t0 = Clock::now();
      for (const Sample& smp : sim.log()) {
        rows.append(out, smp);
        if (out.size() >= (1u << 20) - 4096) out.clear();
      }
      out.clear();
      if (pass > 0)
        passes.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    }
    const double fmt = percentile(passes, 0.5);
    std::printf("%16s %6ld %18.1f   (+ %.1f)\n", li, c.rows, c.run_ms, fmt);
  }
  return 0;
}

/// --comparison: the README's table of E-SSPC, NMPC and NMPC + learned model (comparison.h),
/// with the learning and the sample times measured on this machine.
int comparison() {
  const auto t0 = Clock::now();
  ComparisonOptions o;
  o.progress = [](const std::string& s) { std::fprintf(stderr, "%s\n", s.c_str()); };
  const Comparison c = nmpcComparison(o);
  std::printf("%s", comparisonMarkdown(c).c_str());
  std::printf(
      "\nLearned models (from the circle): nominal plant %.3g -> %.3g m/s^2, mismatch %.3g -> "
      "%.3g m/s^2 (linear path alone %.3g); learning both took %.1f s, everything %.1f s\n",
      c.nominal_model.nominal_validation_rms, c.nominal_model.validation_rms,
      c.mismatch_model.nominal_validation_rms, c.mismatch_model.validation_rms,
      c.mismatch_model.linear_validation_rms, c.learn_seconds,
      std::chrono::duration<double>(Clock::now() - t0).count());
  return 0;
}

/// The simulation loop's own wall time [ms] of one headless run of `binary` on `preset`: the
/// "wall_time_s" of its summary (process start-up and output excluded). Negative on failure.
double summaryLoopMs(const std::string& binary, const std::string& preset) {
  const std::string cmd =
      "'" + binary + "' --headless --scenario '" + preset + "' --summary - 2>/dev/null";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return -1;
  std::string out;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;)
    out.append(buf, n);
  if (pclose(p) != 0) return -1;
  const std::string key = "\"wall_time_s\":";
  const std::size_t at = out.find(key);
  return at == std::string::npos ? -1 : 1e3 * std::strtod(out.c_str() + at + key.size(), nullptr);
}

/// --ab OTHER [ROUNDS] [PRESET]: this build's quadtrack against another binary, in alternating
/// headless runs (this VM's speed drifts by tens of percent over minutes, so only interleaved
/// runs compare two builds), each timed by the loop's own wall_time_s.
int abComparison(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "quadtrack_bench --ab: usage: --ab OTHER_QUADTRACK [ROUNDS] [PRESET]\n");
    return 2;
  }
  const std::string other = argv[2], mine = QUADTRACK_BINARY;
  const int rounds = argc > 3 ? std::atoi(argv[3]) : 40;
  const std::string name = argc > 4 ? argv[4] : "mpc-circle";
  if (other.find('\'') != std::string::npos || name.find('\'') != std::string::npos ||
      access(other.c_str(), X_OK) != 0) {
    std::fprintf(stderr, "quadtrack_bench --ab: '%s' is not an executable file without quotes\n",
                 other.c_str());
    return 2;
  }
  if (rounds < 1 || rounds > 10000) {
    std::fprintf(stderr, "quadtrack_bench --ab: ROUNDS = %s, allowed 1..10000\n", argv[3]);
    return 2;
  }
  std::vector<double> a, b;
  for (int r = 0; r < rounds; ++r) {
    const double x = summaryLoopMs(mine, name), y = summaryLoopMs(other, name);
    if (x < 0 || y < 0) {
      std::fprintf(stderr, "quadtrack_bench --ab: round %d: %s gave no summary for preset '%s'\n",
                   r + 1, (x < 0 ? mine : other).c_str(), name.c_str());
      return 1;
    }
    a.push_back(x);
    b.push_back(y);
  }
  std::vector<double> ratio;
  for (int r = 0; r < rounds; ++r)
    ratio.push_back(a[r] / b[r]);
  std::printf("A/B on %s, %d alternating headless runs each, the loop's own wall_time_s\n",
              name.c_str(), rounds);
  std::printf("  A %-40s median %8.2f ms   p10 %8.2f   p90 %8.2f\n", mine.c_str(),
              percentile(a, 0.5), percentile(a, 0.1), percentile(a, 0.9));
  std::printf("  B %-40s median %8.2f ms   p10 %8.2f   p90 %8.2f\n", other.c_str(),
              percentile(b, 0.5), percentile(b, 0.1), percentile(b, 0.9));
  std::printf("  A / B per round: median %.3f   p10 %.3f   p90 %.3f\n", percentile(ratio, 0.5),
              percentile(ratio, 0.1), percentile(ratio, 0.9));
  return 0;
}

constexpr const char* kUsage =
    "usage: quadtrack_bench [PRESET [REPEATS]]   the core's speed figures (default mpc-circle, "
    "20)\n"
    "       quadtrack_bench --scaling             cost against duration, horizon, MPC dt, log\n"
    "       quadtrack_bench --comparison          the comparison's cost\n"
    "       quadtrack_bench --ab OTHER_QUADTRACK [ROUNDS] [PRESET]\n"
    "                                             interleaved A/B of two quadtrack builds\n"
    "Figures are printed, not asserted; README.md, \"Speed\", shows them.\n";

int main(int argc, char** argv) {
  if (argc > 1 && (std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h")) {
    std::fputs(kUsage, stdout);
    return 0;
  }
  if (argc > 1 && std::string(argv[1]) == "--ab") return abComparison(argc, argv);
  if (argc > 1 && std::string(argv[1]) == "--scaling") return scaling();
  if (argc > 1 && std::string(argv[1]) == "--comparison") return comparison();
  const std::string name = argc > 1 ? argv[1] : "mpc-circle";
  const int repeats = argc > 2 ? std::max(1, std::atoi(argv[2])) : 20;
  const auto sc = preset(name);
  if (!sc) {
    std::fprintf(stderr, "quadtrack_bench: unknown preset '%s' (quadtrack --list-scenarios)\n%s",
                 name.c_str(), kUsage);
    return 2;
  }
  std::printf("QuadTrack core benchmark: preset %s, %.0f s simulated, %d runs\n", name.c_str(),
              sc->duration_s, repeats);

  // Each run is followed by the reference loop over the same simulated time: their ratio per
  // round is what this machine's drifting speed (+-50 % within minutes) leaves alone, where
  // medians taken a minute apart did not (1.14x to 2.18x in one morning).
  std::vector<double> wall_ms, mpc_ns, ref_ms, ratio;
  long steps = 0, evals = 0;
  double ref_sink = 0;
  for (int r = 0; r < repeats; ++r) {
    Simulation sim(*sc);
    const auto t0 = Clock::now();
    sim.run();
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    wall_ms.push_back(ms);
    mpc_ns.insert(mpc_ns.end(), sim.mpcSolveNs().begin(), sim.mpcSolveNs().end());
    steps = sim.integratorStats().steps;
    evals = sim.integratorStats().evaluations;
    ref_ms.push_back(referenceLoopMs(sc->vehicle, sc->duration_s, ref_sink));
    ratio.push_back(ms / ref_ms.back());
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
  std::printf(
      "  plain RK4 reference loop (1 ms, %ld steps, 4 evaluations each, libm sin/cos), run after "
      "each run: median %.2f ms;\n  the loop costs %.2fx the reference (median of the %d "
      "rounds' ratios, %.2f-%.2fx)%s\n",
      std::lround(sc->duration_s / 1e-3), percentile(ref_ms, 0.5), percentile(ratio, 0.5), repeats,
      *std::min_element(ratio.begin(), ratio.end()), *std::max_element(ratio.begin(), ratio.end()),
      ref_sink == 12345.678 ? " " : "");

  {
    // The Dormand-Prince kernel per instruction set (KernelIsa, the same bits from each):
    // alternating runs, the ratio per round.
    const KernelIsa in_use = kernelIsa();
    if (kernelIsaAvailable(KernelIsa::kAvx2)) {
      std::vector<double> base_ms, avx_ms, kernel_ratio;
      for (int r = 0; r < repeats; ++r) {
        for (const KernelIsa isa : {KernelIsa::kBaseline, KernelIsa::kAvx2}) {
          setKernelIsa(isa);
          Simulation sim(*sc);
          const auto t0 = Clock::now();
          sim.run();
          (isa == KernelIsa::kAvx2 ? avx_ms : base_ms)
              .push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
        }
        kernel_ratio.push_back(avx_ms.back() / base_ms.back());
      }
      std::printf(
          "  kernel (in use: %s): avx2 median %.2f ms, baseline (SSE2) %.2f ms; avx2 / baseline "
          "per round median %.3f (%.3f-%.3f)\n",
          toString(in_use), percentile(avx_ms, 0.5), percentile(base_ms, 0.5),
          percentile(kernel_ratio, 0.5),
          *std::min_element(kernel_ratio.begin(), kernel_ratio.end()),
          *std::max_element(kernel_ratio.begin(), kernel_ratio.end()));
      setKernelIsa(in_use);
    } else {
      std::printf("  kernel (in use: %s): this CPU has no AVX2\n", toString(in_use));
    }
  }

  {
    // The same run in the real world of docs/model.md §13, every option on: lagged rotors with
    // a rate bound, drag, a constant wind, a gust, Dryden turbulence, noise on every group, a
    // delay and a heavier plant, flown by the offset-free, constrained E-SSPC; against the ideal
    // mpc-circle, interleaved. The world is the scenario file whose CSV is a recorded contract
    // (tests/golden/world.sha256), so the bench and the golden test fly the same run.
    const Scenario world = loadScenario(QUADTRACK_WORLD_SCENARIO);
    const Scenario ideal_circle = *preset("mpc-circle");
    std::vector<double> ideal_ms, world_ms;
    long world_evals = 0;
    RunStatus world_status = RunStatus::kRunning;
    for (int r = 0; r < repeats; ++r) {
      for (int which = 0; which < 2; ++which) {
        Simulation sim(which ? world : ideal_circle);
        const auto t0 = Clock::now();
        sim.run();
        (which ? world_ms : ideal_ms)
            .push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
        if (which) {
          world_evals = sim.integratorStats().evaluations;
          world_status = sim.status();
        }
      }
    }
    const double ideal = percentile(ideal_ms, 0.5), real = percentile(world_ms, 0.5);
    // The ratio per round (each world run against the ideal run next to it): this host's speed
    // drifts within seconds, which the ratio of two medians taken apart would carry.
    std::vector<double> per_round;
    for (std::size_t r = 0; r < world_ms.size(); ++r)
      per_round.push_back(world_ms[r] / ideal_ms[r]);
    std::printf(
        "\nreal world on (%s: rotor lag, drag, wind, gust, Dryden, noise, delay, +10 %% mass; "
        "offset-free constrained E-SSPC) against mpc-circle\n",
        world.name.c_str());
    std::printf(
        "  wall time        median %8.2f ms   ideal %8.2f ms   ratio per round median %.2fx "
        "(%.2f-%.2fx; goal <= 3x)\n",
        real, ideal, percentile(per_round, 0.5), percentile(per_round, 0.0),
        percentile(per_round, 1.0));
    std::printf("  integrator       %ld evaluations per run, %s\n", world_evals,
                toString(world_status));
  }

  {
    // What a study pays per candidate besides the flight: building the Simulation (controllers,
    // the E-SSPC's precomputed matrices, the integrator).
    std::vector<double> build_us;
    for (int r = 0; r < 200; ++r) {
      const auto t0 = Clock::now();
      Simulation sim(*sc);
      build_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
      if (sim.time() != 0) std::printf(" ");
    }
    std::printf(
        "  set-up (Simulation built from the description) median %.1f us = %.2f %% of "
        "the run\n",
        percentile(build_us, 0.5), 100 * percentile(build_us, 0.5) * 1e-3 / med);

    // CSV rows as the streamed headless run formats them.
    Simulation sim(*sc);
    sim.run();
    const std::vector<Sample>& log = sim.log();
    // In turn: the writer the headless run uses (the row's decimals together, in AVX-512 lanes
    // where the CPU has them, a repeated value's text copied), the same without the lanes, and
    // every cell by writeShortest on its own.
    const bool lanes = detail::shortestBatchVectorised();
    std::vector<double> csv_ms, scalar_ms, cells_ms;
    std::size_t bytes = 0;
    for (int r = 0; r < 30; ++r) {
      std::string out;
      out.reserve(600 * log.size());
      const int variant = r % 3;
      if (variant == 1 && !detail::setShortestBatchVectorised(false)) continue;
      const auto t0 = Clock::now();
      if (variant < 2) {
        CsvRowWriter rows;
        for (const Sample& smp : log)
          rows.append(out, smp);
      } else {
        for (const Sample& smp : log)
          appendCsvRow(out, smp);
      }
      const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      detail::setShortestBatchVectorised(lanes);
      (variant == 0 ? csv_ms : variant == 1 ? scalar_ms : cells_ms).push_back(ms);
      bytes = out.size();
    }
    const double cm = percentile(csv_ms, 0.5), cells = percentile(cells_ms, 0.5);
    std::printf("\nCSV formatting, %zu rows (%.2f MB)\n", log.size(), bytes / 1e6);
    std::printf(
        "  median %.2f ms = %.0f ns/row, %.0f MB/s (%.0f %% of the simulation loop); the "
        "row's decimals %s\n",
        cm, cm * 1e6 / log.size(), bytes / 1e3 / cm, 100 * cm / med,
        lanes ? "in AVX-512 lanes" : "one by one (no AVX-512 here)");
    if (!scalar_ms.empty()) {
      const double sm = percentile(scalar_ms, 0.5);
      std::printf("  the same without the lanes %.2f ms = %.0f ns/row: %.2fx\n", sm,
                  sm * 1e6 / log.size(), sm / cm);
    }
    std::printf(
        "  every cell by writeShortest (no batch, no repeated text copied) %.2f ms = %.0f "
        "ns/row: %.2fx\n",
        cells, cells * 1e6 / log.size(), cells / cm);
  }

  {
    // The headless --csv's pipeline in process (csv_stream.h): the run at log_interval = 0.001
    // streamed in batches as cli.cpp does, the file's write a no-op (the kernel's copy is the
    // process figures' below), so what is printed is how the simulation's thread and the
    // helpers shared the formatting.
    Scenario c = *sc;
    c.log_interval_s = 0.001;
    struct Rows final : SampleSink {
      CsvColumns columns;
      std::vector<double> rows;  // csvCells, as cli.cpp hands them over
      void logged(const Sample& smp) override { appendCsvCells(rows, smp, columns); }
      void metric(const Sample&) override {}
    };
    std::vector<double> loop_ms;
    CsvStreamWriter::Stats st;
    long rows_total = 0;
    for (int r = 0; r < 9; ++r) {
      Rows sink;
      sink.columns = CsvColumns::forRun(c);
      Simulation sim(c, &sink);
      std::size_t bytes = 0;
      CsvStreamWriter w(CsvStreamWriter::WriteMany([&](std::span<const std::string_view> chunks) {
                          for (const std::string_view piece : chunks)
                            bytes += piece.size();
                          return std::string();
                        }),
                        sink.columns, CsvStreamWriter::helpersForThisMachine());
      const long chunk = CsvStreamWriter::ticksPerBatch(c);
      sink.rows.reserve(CsvStreamWriter::rowsPerBatch(c) *
                        static_cast<std::size_t>(sink.columns.count()));
      rows_total = 0;
      const auto t0 = Clock::now();
      while (sim.status() == RunStatus::kRunning) {
        sim.advance(chunk);
        rows_total += static_cast<long>(sink.rows.size()) / sink.columns.count();
        if (!sink.rows.empty()) (void)w.push(sink.rows);
      }
      (void)w.finish();
      loop_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
      if (r == 4 || loop_ms.size() == 1) st = w.stats();
      if (bytes == 0) std::printf(" ");
    }
    std::printf(
        "\nstreamed CSV in process (log 0.001 s, %ld rows, %d helper(s), file write discarded)\n",
        rows_total, CsvStreamWriter::helpersForThisMachine());
    std::printf("  loop + formatting median %.1f ms (the simulation alone %.1f ms above)\n",
                percentile(loop_ms, 0.5), med);
    const double per_row =
        (st.caller_format_ms + st.helper_format_ms) * 1e6 / static_cast<double>(rows_total);
    std::printf(
        "  one run: %ld batches, %ld formatted by the simulation's thread (%.1f ms), the rest by "
        "the helpers (%.1f ms); %.0f ns a row; helpers idle %.1f ms; %ld writes\n",
        st.batches, st.batches_by_caller, st.caller_format_ms, st.helper_format_ms, per_row,
        st.helper_wait_ms, st.writes);
  }

#ifdef QUADTRACK_BINARY
  {
    // The whole process, as a user starts it (dynamic loading, parsing, the run, the file).
    // Each CSV job writes a file of its own: a run replaces the output its own previous round
    // left ("replacing"), or, for the "new file" jobs, a file removed before the run (outside
    // the timing). Until 25 December 2026 both log intervals wrote one file in turn, so the
    // 0.01 run paid for freeing the 0.001 run's 20 MB at its rename and the 0.001 run freed
    // only 2 MB: that flattered the ratio (1.23x printed on disk where a fair pair is ~1.7x).
    const std::string pid = std::to_string(::getpid());
    const std::string disk = "/tmp/quadtrack_bench_" + pid, ram = "/dev/shm/quadtrack_bench_" + pid;
    struct Job {
      const char* label;
      std::vector<std::string> args;
      std::string target;  ///< the CSV (removed before each run when `fresh`)
      bool fresh = false;
    };
    const auto csvJob = [&](const char* label, const std::string& file, const char* log,
                            bool fresh) {
      Job j{label,
            {"--headless", "--scenario", name, "--set", std::string("log_interval=") + log, "--csv",
             file},
            file,
            fresh};
      return j;
    };
    std::vector<Job> jobs = {
        {"--help", {"--help"}, "", false},
        {"--headless, no output", {"--headless", "--scenario", name}, "", false},
        csvJob("--csv, replacing (log 0.01 s)", disk + "_a.csv", "0.01", false),
        csvJob("--csv, replacing (log 0.001 s)", disk + "_b.csv", "0.001", false),
        csvJob("--csv, new file (log 0.01 s)", disk + "_c.csv", "0.01", true),
        csvJob("--csv, new file (log 0.001 s)", disk + "_d.csv", "0.001", true)};
    // The same to a RAM file system: the CPU's share without the disk's (the commit's fsync
    // waits for 10x the bytes to reach the disk above).
    const bool shm = ::access("/dev/shm", W_OK) == 0;
    if (shm) {
      jobs.push_back(csvJob("tmpfs, replacing (log 0.01 s)", ram + "_a.csv", "0.01", false));
      jobs.push_back(csvJob("tmpfs, replacing (log 0.001 s)", ram + "_b.csv", "0.001", false));
      jobs.push_back(csvJob("tmpfs, new file (log 0.01 s)", ram + "_c.csv", "0.01", true));
      jobs.push_back(csvJob("tmpfs, new file (log 0.001 s)", ram + "_d.csv", "0.001", true));
    }
    std::printf("\nprocess wall time (%s), median of 15, interleaved\n", QUADTRACK_BINARY);
    std::vector<std::vector<double>> t(jobs.size());
    for (int r = 0; r < 15; ++r)
      for (std::size_t j = 0; j < jobs.size(); ++j) {
        if (jobs[j].fresh) std::remove(jobs[j].target.c_str());
        t[j].push_back(processMs(jobs[j].args));
      }
    for (std::size_t j = 0; j < jobs.size(); ++j)
      std::printf("  %-34s %7.1f ms\n", jobs[j].label, percentile(t[j], 0.5));
    const auto rowsRatio = [&](std::size_t j) {
      return percentile(t[j + 1], 0.5) / percentile(t[j], 0.5);
    };
    std::printf(
        "  log 0.001 s / log 0.01 s (10x the rows; goal <= 1.3x): on disk %.2fx replacing, %.2fx "
        "to a new file",
        rowsRatio(2), rowsRatio(4));
    if (shm)
      std::printf("; to tmpfs %.2fx replacing, %.2fx to a new file", rowsRatio(6), rowsRatio(8));
    std::printf("\n");
    if (shm) {
      // What the 1.3x goal leaves, against what the file alone costs: the 0.001 run's bytes
      // written through the same atomic writer (unnamed temporary, ~130 kB pieces, fsync, rename
      // over the previous file), no formatting, no simulation.
      const std::string& shm_csv = jobs[7].target;
      struct stat st {};
      if (::stat(shm_csv.c_str(), &st) == 0 && st.st_size > 0) {
        const std::string piece(130 * 1024, '1');
        const long long total = st.st_size;
        std::vector<double> write_ms;
        for (int r = 0; r < 15; ++r) {
          const auto t0 = std::chrono::steady_clock::now();
          OutputTransaction out;
          std::size_t h = 0;
          bool ok = out.open(shm_csv, h).empty();
          for (long long done = 0; ok && done < total; done += static_cast<long long>(piece.size()))
            ok = out.append(h, std::string_view(piece).substr(
                                   0, static_cast<std::size_t>(std::min<long long>(
                                          total - done, static_cast<long long>(piece.size())))))
                     .empty();
          ok = ok && out.commit().empty();
          if (ok)
            write_ms.push_back(
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                    .count());
        }
        if (!write_ms.empty())
          std::printf(
              "  the goal leaves %.1f ms over the 0.01 run for the 10x rows; writing the 0.001 "
              "run's %.1f MB alone (no formatting, replacing a file as large) takes %.1f ms to "
              "tmpfs, in the kernel\n",
              0.3 * percentile(t[6], 0.5), total / 1e6, percentile(write_ms, 0.5));
      }
    }
    for (const Job& j : jobs)
      if (!j.target.empty()) std::remove(j.target.c_str());
  }
#endif

  if (!mpc_ns.empty()) {
    std::printf("\nMPC sample (z + x-y E-SSPC, reference angles), %zu samples\n", mpc_ns.size());
    std::printf("  p50 %7.2f us   p99 %7.2f us   max %7.2f us\n", percentile(mpc_ns, 0.5) * 1e-3,
                percentile(mpc_ns, 0.99) * 1e-3,
                *std::max_element(mpc_ns.begin(), mpc_ns.end()) * 1e-3);

    {
      // The constrained E-SSPC (docs/model.md §13.6): the set point, whose climb keeps the tilt
      // and thrust bounds active, sampled as the run goes (each MPC sample = two QPs).
      Scenario c = *preset("mpc-setpoint");
      c.mpc.tilt_limit_rad = std::numeric_limits<double>::infinity();
      c.mpc.constraints.enabled = true;
      c.vehicle.omega_max_radps = 300;
      std::vector<double> all;
      LatencyHistogram qp;
      long iters = 0;
      for (int r = 0; r < repeats; ++r) {
        Simulation sim(c);
        sim.run();
        const auto& ns = sim.mpcSolveNs();
        all.insert(all.end(), ns.begin(), ns.end());
        qp.merge(sim.qpSolveTimes());
        iters = std::max(iters, sim.counters().qp_iterations_max);
        if (r == 0)
          std::printf(
              "\nconstrained E-SSPC (mpc-setpoint, hp = hc = %d, tilt 0.3 rad, U1 <= %.1f N), "
              "%s, binding in %ld of %ld samples\n",
              c.mpc.hp, 4 * c.vehicle.thrust_coeff * 300 * 300, toString(sim.status()),
              sim.counters().constraint_active_samples, sim.counters().mpc_steps);
      }
      std::printf(
          "  QP solve (box solver, warm-started), %lld solves: p50 %6.2f us   p99 %6.2f us   "
          "max %6.2f us (goal p99 <= 20 us); at most %ld iterations\n",
          static_cast<long long>(qp.count()), qp.quantileNs(0.5) * 1e-3, qp.quantileNs(0.99) * 1e-3,
          qp.maxNs() * 1e-3, iters);
      std::printf("  MPC sample with both QPs: p50 %7.2f us   p99 %7.2f us   max %7.2f us\n",
                  percentile(all, 0.5) * 1e-3, percentile(all, 0.99) * 1e-3,
                  *std::max_element(all.begin(), all.end()) * 1e-3);
    }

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

  {
    // Nonlinear MPC on the full model (docs/model.md §17): horizon 20 at 20 Hz, one real-time
    // iteration per sample, on the figure-eight preset and on the 40 s circle.
    for (const char* name_n : {"nmpc-figure8", "mpc-circle"}) {
      Scenario n = *preset(name_n);
      n.controller = ControllerType::kNmpc;
      LatencyHistogram samples, qps;
      std::vector<double> wall;
      RunStatus st = RunStatus::kRunning;
      double rmse = 0;
      const int reps = std::max(1, repeats / 4);
      for (int r = 0; r < reps; ++r) {
        Simulation sim(n);
        const auto t0 = Clock::now();
        sim.run();
        wall.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
        samples.merge(sim.sampleTimes());
        qps.merge(sim.qpSolveTimes());
        st = sim.status();
        rmse = summarize(sim, 0).rmse_pos_last_half.value_or(NAN);
      }
      const double w = percentile(wall, 0.5);
      std::printf(
          "\nNMPC on %s (N = %d, dt = %.3g s, RK4 x %d, RTI), %s, last-half RMSE %.2e m\n"
          "  sample p50 %7.1f us   p99 %7.1f us   max %7.1f us (goal p99 <= 2000 us); QP step "
          "(condense + solve) p50 %.1f us\n"
          "  %.0f s of flight in %.3f s = %.0fx real time (goal >= 20x)\n",
          name_n, n.nmpc.horizon, n.nmpc.dt_s, n.nmpc.rk4_steps, toString(st), rmse,
          samples.quantileNs(0.5) * 1e-3, samples.quantileNs(0.99) * 1e-3, samples.maxNs() * 1e-3,
          qps.quantileNs(0.5) * 1e-3, n.duration_s, w, n.duration_s / w);
    }
  }

  {
    // Learning the NMPC's model correction (docs/model.md §18) with the default spec on the
    // circle under the README's mismatch, then the NMPC flying the 40 s circle with it.
    const Scenario m = applyOverrides(
        *preset("mpc-circle"), {"controller=nmpc", "plant.mass=1.3", "plant.drag=[0.3,0.3,0.3]",
                                "environment.wind.constant=[1.5,0,0]"});
    const LearnSpec spec;
    const auto t0 = Clock::now();
    const LearnResult r = learnModel(m, spec);
    const double total = std::chrono::duration<double>(Clock::now() - t0).count();
    const LearnedModelInfo& i = r.model.info;
    std::printf(
        "\nLearning the model correction (default spec: %d flights of %.0f s, network %ld "
        "weights), mpc-circle with mismatch\n"
        "  flying %.2f s + training %.2f s = %.2f s (goal <= 60 s); %ld + %ld windows, %d epochs "
        "(best %d)\n"
        "  one-step residual on the validation blocks: nominal %.3f -> learned %.4f m/s^2\n",
        i.flights, spec.flight_duration_s, r.model.net.parameterCount(), r.seconds_flying,
        r.seconds_training, total, i.train_samples, i.validation_samples, i.epochs, i.best_epoch,
        i.nominal_validation_rms, i.validation_rms);
    Scenario with = m;
    with.nmpc.learned = std::make_shared<const LearnedModel>(r.model);
    with.nmpc.learned_model = with.nmpc.learned_loaded = "bench";
    for (const Scenario* s : {&m, static_cast<const Scenario*>(&with)}) {
      Simulation sim(*s);
      const auto t1 = Clock::now();
      sim.run();
      const double w = std::chrono::duration<double>(Clock::now() - t1).count();
      std::printf(
          "  NMPC%s: last-half RMSE %.2e m, sample p50 %.1f us p99 %.1f us, %.0fx real "
          "time\n",
          s == &m ? "                " : " + learned model",
          summarize(sim, 0).rmse_pos_last_half.value_or(NAN),
          sim.sampleTimes().quantileNs(0.5) * 1e-3, sim.sampleTimes().quantileNs(0.99) * 1e-3,
          s->duration_s / w);
    }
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
    std::printf("\nPSO tuning, %d particles x %d iterations, %zu weights (the persistent pool)\n",
                spec.pso.swarm, spec.pso.iterations, spec.params.size());
    double one_s = 0;
    for (int threads : {1, 2}) {
      spec.pso.threads = threads;
      const auto t0 = Clock::now();
      const TuneResult r = tune(*sc, spec);
      const double s = std::chrono::duration<double>(Clock::now() - t0).count();
      if (threads == 1) one_s = s;
      std::printf(
          "  %d thread%s: %ld runs in %.1f s = %.0f runs/s%s; SSE %.4g -> %.4g (-%.1f %%), "
          "%ld penalised\n",
          threads, threads == 1 ? " " : "s", r.evaluations, s, r.evaluations / s,
          threads == 1 ? "" : (" (" + std::to_string(one_s / s).substr(0, 4) + "x)").c_str(),
          r.initial_cost, r.best_cost, 100 * (1 - r.best_cost / r.initial_cost), r.penalised);
    }
  }
  return 0;
}
