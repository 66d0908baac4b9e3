// bench_fidelity: what each step of simulation fidelity costs and what it buys, and what each
// modelled effect costs, measured side by side on one scene (default: the blade).
//
//   build/bin/bench_fidelity [--scene examples/blade.toml] [--threads 2] [--repeats 3]
//
// Part 1, fidelity against error: laser samples per frame (per image column in view), frame
// subsampling and coverage sample density; wall time of a scan and the error of coverage and the
// ps medians relative to the highest-fidelity run (8192 samples, every frame, 800k coverage
// samples). Part 2, cost of each effect: the scan with and without noise, distortion, a fixture,
// a frame image, and the housing/collision check. Part 3, feature uncertainty against fidelity:
// laser samples, frame stride and Monte Carlo trials against the expanded uncertainty U (and the
// flatness value) of the blade root platform's top face with eq. (7) noise sigma_l = 0.1 px,
// relative to the highest-fidelity run (8192 samples, every frame, 4000 trials).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <tbb/global_control.h>

#include "bench_util.hpp"
#include "lts/catalog/catalog.hpp"
#include "lts/sim/output.hpp"
#include "lts/sim/scene.hpp"
#include "lts/sim/simulator.hpp"
#include "lts/uncertainty/uncertainty.hpp"

namespace {
using namespace lts;
using clk = std::chrono::steady_clock;

using bench::median;

struct Row {
  double seconds;
  sim::Metrics m;
};

template <class F>
Row timed(int repeats, const F& f) {
  std::vector<double> t;
  sim::Metrics m;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = clk::now();
    m = f();
    t.push_back(std::chrono::duration<double>(clk::now() - t0).count());
  }
  return {median(t), m};
}

double rel(double a, double ref) { return ref != 0 ? 100.0 * (a - ref) / ref : 0.0; }

}  // namespace

int main(int argc, char** argv) {
  std::string scene_path = std::string(LTS_SOURCE_DIR) + "/examples/blade.toml";
  int threads = 2, repeats = 3;
  CLI::App app{"bench_fidelity: what each step of simulation fidelity and each modelled effect costs"};
  bench::add_run_options(app, scene_path, threads, &repeats);
  if (auto status = lts::apps::parse_command_line(app, argc, argv, "bench_fidelity")) return *status;
  tbb::global_control control(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
  const sim::Scene scene = sim::read_scene(scene_path, catalog::Catalog::builtin());
  fmt::print("bench_fidelity: {} | {} threads | median of {}\n\n", scene_path, threads, repeats);

  // ---- Part 1: fidelity against error ---------------------------------------------------------
  auto with_density = [&](double per_mm2) {
    sim::Scene s = scene;
    s.coverage.samples_per_mm2 = per_mm2;
    return sim::prepare_scene(s, threads);
  };
  sim::PreparedScene base = sim::prepare_scene(scene, threads);
  const double area = base.simulator->samples().size() > 0
                          ? [&] { double a = 0; for (const auto& smp : base.simulator->samples()) a += smp.area_mm2; return a; }()
                          : 1.0;
  sim::PreparedScene dense = with_density(8e5 / area);
  const int columns = base.cameras.front().K.hres;
  sim::ScanOptions ref_opt;
  ref_opt.samples_override = 8192;
  const Row ref = timed(1, [&] { return dense.simulator->scan(dense.cameras, dense.laser, dense.trajectory, scene.housing, ref_opt).metrics; });
  fmt::print("reference: 8192 samples, every frame, {} coverage samples: coverage {:.4f}, ps_x {:.5f}, ps_y {:.5f}, "
             "ps_z {:.5f} mm, {:.3f} s\n\n",
             dense.simulator->samples().size(), ref.m.coverage_fraction, ref.m.ps_x_mm.median, ref.m.ps_y_mm.median,
             ref.m.ps_z_mm.median, ref.seconds);
  fmt::print("{:<34} {:>9} {:>14} {:>10} {:>10} {:>10}\n", "setting", "seconds", "coverage pts", "ps_x %", "ps_y %",
             "ps_z %");
  auto print = [&](const std::string& what, const Row& r) {
    fmt::print("{:<34} {:>9.3f} {:>+14.3f} {:>+10.2f} {:>+10.2f} {:>+10.2f}\n", what, r.seconds,
               100 * (r.m.coverage_fraction - ref.m.coverage_fraction), rel(r.m.ps_x_mm.median, ref.m.ps_x_mm.median),
               rel(r.m.ps_y_mm.median, ref.m.ps_y_mm.median), rel(r.m.ps_z_mm.median, ref.m.ps_z_mm.median));
  };
  for (int samples : {256, 512, 1024, 2048, 4096}) {
    sim::ScanOptions o;
    o.samples_override = samples;
    // Samples per column in view: the fan covers more than the sensor's width, so report the
    // fan samples per image column over the sensor's columns.
    const Row r = timed(repeats, [&] { return dense.simulator->scan(dense.cameras, dense.laser, dense.trajectory, scene.housing, o).metrics; });
    print(fmt::format("samples {:5d} ({:.2f} per column)", samples, static_cast<double>(samples) / columns), r);
  }
  for (int stride : {2, 4, 8, 16}) {
    sim::ScanOptions o;
    o.frame_stride = stride;
    const Row r = timed(repeats, [&] { return dense.simulator->scan(dense.cameras, dense.laser, dense.trajectory, scene.housing, o).metrics; });
    print(fmt::format("frame stride {}", stride), r);
  }
  for (double n : {2e4, 5e4, 2e5}) {
    sim::PreparedScene p = with_density(n / area);
    const Row r = timed(repeats, [&] { return p.simulator->scan(p.cameras, p.laser, p.trajectory, scene.housing).metrics; });
    print(fmt::format("coverage samples {:.0f}", n), r);
  }

  // ---- Part 2: what each modelled effect costs ------------------------------------------------
  fmt::print("\n{:<44} {:>9} {:>9}\n", "effect (scan + measure)", "seconds", "ratio");
  sim::HousingSpec no_housing;
  auto scan_measure = [&](const sim::PreparedScene& p, const sim::HousingSpec& h, const sim::NoiseSpec& noise) {
    auto r = p.simulator->scan(p.cameras, p.laser, p.trajectory, h);
    auto m = p.simulator->measure(r, p.cameras, p.laser, p.trajectory, noise, 1);
    return r.metrics;
  };
  const Row plain = timed(repeats, [&] { return scan_measure(base, no_housing, {}); });
  auto effect = [&](const std::string& what, const Row& r) {
    fmt::print("{:<44} {:>9.3f} {:>9.2f}\n", what, r.seconds, r.seconds / plain.seconds);
  };
  effect("none (ideal sensor, no housing)", plain);
  sim::NoiseSpec noise;
  noise.laser_sigma_px = 0.1;
  noise.position_sigma_mm = {0.002, 0.002, 0.002};
  noise.sync_jitter_us = 20;
  effect("noise (eq. 7 + eq. 11 + desync)", timed(repeats, [&] { return scan_measure(base, no_housing, noise); }));
  {
    sim::Scene s = scene;
    for (auto& c : s.cameras) c.distortion.a = {-0.12, 0.03, 0, 0, 0}, c.distortion.p = {0.0005, -0.0003, 0, 0};
    sim::PreparedScene p = sim::prepare_scene(s, threads);
    effect("distortion (radial + tangential)", timed(repeats, [&] { return scan_measure(p, no_housing, {}); }));
  }
  {
    sim::Scene s = scene;
    sim::FixtureSpec f;
    f.mesh = std::string(LTS_SOURCE_DIR) + "/examples/clamp.obj";
    f.placement.translate_mm = {45, 0, 0};
    s.fixtures.push_back(f);
    sim::PreparedScene p = sim::prepare_scene(s, threads);
    effect("a fixture (clamp.obj beside the part)", timed(repeats, [&] { return scan_measure(p, no_housing, {}); }));
  }
  effect("housing and collision check", timed(repeats, [&] { return scan_measure(base, scene.housing, {}); }));
  effect("one frame image (PNG, in memory)", timed(repeats, [&] {
           auto r = base.simulator->scan(base.cameras, base.laser, base.trajectory, no_housing);
           auto m = base.simulator->measure(r, base.cameras, base.laser, base.trajectory, {}, 1);
           std::ostringstream png;
           sim::write_frame_png(png, base.cameras.front(), r, m, 0, 0);
           return r.metrics;
         }));

  // ---- Part 3: feature uncertainty against fidelity -------------------------------------------
  {
    sim::Mesh mesh = sim::load_mesh(scene.part_mesh);
    if (bench::split_top_face(mesh, "platform", "platform_top") == 0) {
      fmt::print("\n(part 3 skipped: the part has no 'platform' group)\n");
      return 0;
    }
    sim::Scene s = scene;
    s.noise = {};
    s.noise.laser_sigma_px = 0.1;  // eq. (7); as bench_trade (docs/BENCHMARKS.md, the design trade)
    s.noise.seed = 1;
    sim::FeatureSpec off;
    off.name = "platform top offset";
    off.kind = "plane";
    off.group = "platform_top";
    off.tolerance_mm = 0.05;
    sim::FeatureSpec flat = off;
    flat.name = "platform top flatness";
    flat.kind = "flatness";
    flat.tolerance_mm = 0.02;
    s.features = {off, flat};
    const sim::Simulator simulator(mesh, s.part, {}, s.coverage, threads);
    struct U3 {
      double seconds = 0, U_off = 0, flat = 0, U_flat = 0;
      std::size_t points = 0;
    };
    auto run = [&](int samples, int stride, std::size_t trials) {
      U3 u;
      const auto t0 = clk::now();
      sim::ScanOptions o;
      o.samples_override = samples;
      o.frame_stride = stride;
      o.coverage = false;
      o.clearance = false;
      const sim::ScanResult r = simulator.scan(base.cameras, base.laser, base.trajectory, no_housing, o);
      uncertainty::McOptions mo;
      mo.trials = trials;
      mo.seed = 1;
      mo.threads = threads;
      mo.sample_std_trials = 0;
      const uncertainty::UncertaintyResult ur = uncertainty::run_uncertainty(simulator, r, base.cameras, base.laser, base.trajectory, s, mo);
      u.seconds = std::chrono::duration<double>(clk::now() - t0).count();
      u.U_off = ur.features[0].U_mm;
      u.flat = ur.features[1].stats.estimate_mm;
      u.U_flat = ur.features[1].U_mm;
      u.points = ur.features[0].n_points;
      return u;
    };
    const U3 ref3 = run(8192, 1, 4000);
    fmt::print("\nfeature uncertainty (platform top, sigma_l 0.1 px): reference 8192 samples, every frame, 4000 trials: "
               "{} points, U(offset) {:.3g} um, flatness {:.2f} +- {:.3f} um, {:.2f} s\n",
               ref3.points, 1e3 * ref3.U_off, 1e3 * ref3.flat, 1e3 * ref3.U_flat, ref3.seconds);
    fmt::print("{:<34} {:>9} {:>9} {:>12} {:>12} {:>14}\n", "setting (scan + trials)", "seconds", "points", "U offset %",
               "flatness %", "U flatness %");
    auto row = [&](const std::string& what, const U3& u) {
      fmt::print("{:<34} {:>9.3f} {:>9} {:>+12.1f} {:>+12.1f} {:>+14.1f}\n", what, u.seconds, u.points,
                 rel(u.U_off, ref3.U_off), rel(u.flat, ref3.flat), rel(u.U_flat, ref3.U_flat));
    };
    for (int samples : {512, 1024, 2048, 4096}) row(fmt::format("samples {:5d}, 1000 trials", samples), run(samples, 1, 1000));
    for (int stride : {2, 4, 8}) row(fmt::format("frame stride {}, 1000 trials", stride), run(0, stride, 1000));
    for (std::size_t trials : {20u, 50u, 100u, 200u, 500u, 1000u, 2000u})
      row(fmt::format("{} trials (2048 samples)", trials), run(0, 1, trials));
  }
  return 0;
}
