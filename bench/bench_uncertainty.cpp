// Benchmark of the Monte Carlo uncertainty (lts/uncertainty/uncertainty.hpp): trials per second on the plate
// example's flatness (about 1 million points per trial) and the convergence of the 95 % interval
// width with the number of trials N.
//
//   bench_uncertainty [scene.toml] [--trials N] [--threads T]
//
// Default scene: examples/plate_flatness.toml (relative to the source tree, LTS_SOURCE_DIR).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>

#include <tbb/global_control.h>

#include "bench_util.hpp"
#include "lts/catalog/catalog.hpp"
#include "lts/sim/scene.hpp"
#include "lts/sim/simulator.hpp"
#include "lts/uncertainty/uncertainty.hpp"

#ifndef LTS_SOURCE_DIR
#define LTS_SOURCE_DIR "."
#endif

int main(int argc, char** argv) {
  using namespace lts;
  std::filesystem::path scene_path = std::filesystem::path(LTS_SOURCE_DIR) / "examples/plate_flatness.toml";
  std::size_t trials = 1000;
  int threads = 0;
  CLI::App app{"bench_uncertainty: Monte Carlo trials per second and the interval's convergence"};
  app.add_option("scene", scene_path, "scene file (TOML)")->capture_default_str();
  app.add_option("--trials", trials, "Monte Carlo trials")->capture_default_str();
  app.add_option("--threads", threads, "worker threads (0: all cores)")->capture_default_str();
  if (auto status = lts::apps::parse_command_line(app, argc, argv, "bench_uncertainty")) return *status;
  try {
    std::unique_ptr<tbb::global_control> gc;
    if (threads > 0)
      gc = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);
    const auto t0 = std::chrono::steady_clock::now();
    const sim::Scene scene = sim::read_scene(scene_path, catalog::Catalog::builtin());
    sim::PreparedScene prep = sim::prepare_scene(scene, threads);
    sim::ScanOptions so;
    so.clearance = false;
    const sim::ScanResult scan = prep.simulator->scan(prep.cameras, prep.laser, prep.trajectory, scene.housing, so);
    const double trace_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("scene %s: %zu frames, %zu points, load+trace %.2f s\n", scene_path.filename().c_str(),
                prep.trajectory.frames.size(), scan.observations.size(), trace_s);

    uncertainty::McOptions o;
    o.trials = trials;
    o.seed = scene.noise.seed;
    o.threads = threads;
    const auto t1 = std::chrono::steady_clock::now();
    const uncertainty::UncertaintyResult r =
        uncertainty::run_uncertainty(*prep.simulator, scan, prep.cameras, prep.laser, prep.trajectory, scene, o);
    const double total_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
    std::printf("%zu trials x %zu feature points: %.2f s trials (%.1f trials/s, %.1f M points/s), %.2f s with "
                "model build and per-sample std\n",
                r.trials, r.points_per_trial, r.seconds, r.trials_per_s,
                r.trials_per_s * double(r.points_per_trial) * 1e-6, total_s);
    for (const auto& f : r.features) {
      if (!f.ok) {
        std::printf("  %-16s %s\n", f.name.c_str(), f.reason.c_str());
        continue;
      }
      std::printf("  %-16s %-9s estimate %.6f mm  u %.6f mm  95%% [%.6f, %.6f]  shortest [%.6f, %.6f]  U %.6f  "
                  "U/T %.3f  %s\n",
                  f.name.c_str(), f.quantity.c_str(), f.stats.estimate_mm, f.stats.u_mm, f.stats.interval95_mm[0],
                  f.stats.interval95_mm[1], f.stats.shortest95_mm[0], f.stats.shortest95_mm[1], f.U_mm, f.u_over_t,
                  f.decision.c_str());
    }
    std::printf("interval width (first feature) against N:\n      N   width95_mm\n");
    for (const auto& [n, w] : r.width_vs_trials) std::printf("  %5zu   %.6f\n", n, w);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_uncertainty: %s\n", e.what());
    return 1;
  }
  return 0;
}
