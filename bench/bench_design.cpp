// Benchmarks of the design search.
//   bench_design profile PART PZ CAMERA LENS   cost of one cheap and one full-fidelity simulation
//   bench_design grid PART PZ CAMERA:LENS...   NLopt against a dense grid search on a few pairs:
//       the cycle time each finds (both verified at full fidelity) and the simulations each used
//   bench_design main PART PZ [RIG]            the whole lts-design job, wall time
//   bench_design lasers PART PZ                the closed-form sizing of every pair: one laser against
//       choose_laser over every catalogue laser (each with every axis), microseconds per pair
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <memory>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "lts/catalog/catalog.hpp"
#include "detail.hpp"  // optimize/src: the search's steps
#include "lts/optimize/design.hpp"
#include "lts/sim/mesh.hpp"

using namespace lts;
using clk = std::chrono::steady_clock;

namespace {

double since(clk::time_point t) { return std::chrono::duration<double>(clk::now() - t).count(); }

struct Setup {
  sim::Mesh mesh;
  optimize::DesignRequest q;
  sim::Placement placement;
  std::unique_ptr<sim::Simulator> full;
  optimize::PartInfo part;
  const catalog::Laser* laser = nullptr;
};

void setup(Setup& s, const std::string& part, double pz) {
  s.mesh = sim::load_mesh(part);
  s.q.pz_mm = pz;
  if (const char* e = std::getenv("LTS_COVERAGE")) s.q.coverage_min = std::atof(e);
  // LTS_PY: the profile spacing (mm); "main": lts-design's default, 5 x pz; unset: py = ps_x.
  if (const char* e = std::getenv("LTS_MAX_EVALS")) s.q.max_evals = std::atoi(e);
  if (const char* e = std::getenv("LTS_PY")) s.q.py_mm = std::string(e) == "main" ? 5 * pz : std::atof(e);
  s.placement = optimize::centred_placement(s.mesh);
  s.full = std::make_unique<sim::Simulator>(s.mesh, s.placement, std::vector<sim::Mesh>{},
                                            optimize::coverage_spec(s.q), 0);
  s.part = optimize::part_info(*s.full, s.placement);
  for (const auto& l : catalog::Catalog::builtin().lasers())
    if (!s.laser || l.fan_deg > s.laser->fan_deg) s.laser = &l;
}

const catalog::Axis* fastest_axis() {
  const catalog::Axis* a = nullptr;
  for (const auto& x : catalog::Catalog::builtin().axes())
    if (x.kind == catalog::AxisKind::linear && (!a || x.max_speed > a->max_speed)) a = &x;
  return a;
}

int profile(const std::string& part, double pz, const std::string& cam, const std::string& lens) {
  Setup s;
  setup(s, part, pz);
  const auto& dev = catalog::Catalog::builtin();
  optimize::Pair pair{&dev.camera(cam), &dev.lens(lens)};
  const optimize::Sizing sz = optimize::size_pair(pair, s.laser, fastest_axis(), s.part, s.q);
  if (!sz.design) {
    std::printf("pair dropped: %s\n", sz.reason.c_str());
    return 1;
  }
  optimize::Evaluator ev{s.full.get(), &s.part, &s.q};
  for (int k = 0; k < 3; ++k) {
    const auto t = clk::now();
    const optimize::Performance p = ev.evaluate(*sz.design, pair, s.q.search);
    std::printf("cheap: %.3f s (scan %.3f s), %zu frames, %zu points, coverage %.4f, ps_z %.4g\n", since(t), p.seconds,
                p.frames, p.points, p.coverage, p.ps_z_mm);
  }
  for (int k = 0; k < 3; ++k) {
    // The search's scans run over the whole sensor (rows_needed tells the ROI).
    optimize::Design w = *sz.design;
    w.roi_first = 0;
    w.roi_rows = pair.camera->vres;
    const auto t = clk::now();
    const optimize::Performance p = ev.evaluate(w, pair, s.q.search);
    std::printf("cheap, whole sensor: %.3f s (scan %.3f s), %zu points, coverage %.4f, ps_z %.4g, rows needed %d\n",
                since(t), p.seconds, p.points, p.coverage, p.ps_z_mm, p.rows_needed);
  }
  {
    // Where a cheap scan's time goes.
    const sim::Scene scene = optimize::make_scene(*sz.design, pair, s.part, s.q, {});
    const sim::ScanSetup setup = sim::scan_setup(scene, *s.full);
    const auto& cams = setup.cameras;
    const auto& las = setup.laser;
    const auto& traj = setup.trajectory;
    for (int variant = 0; variant < 4; ++variant) {
      sim::ScanOptions o;
      o.frame_stride = static_cast<int>(traj.frames.size() / 120 + 1);
      o.samples_override = s.q.search.laser_samples;
      o.coverage = variant & 1;
      o.clearance = variant & 2;
      const auto t = clk::now();
      o.coverage_radius_mm = optimize::search_coverage_radius_mm(s.part, *sz.design, s.q.search);
      const sim::ScanResult r = s.full->scan(cams, las, traj, scene.housing, o);
      std::printf("cheap coverage=%d clearance=%d: %.3f s (trace %.3f s)\n", o.coverage, o.clearance, since(t),
                  r.metrics.seconds.trace);
    }
  }
  const auto t = clk::now();
  const optimize::Performance p = ev.evaluate(*sz.design, pair, s.q.verify);
  std::printf("full:  %.3f s (scan %.3f s), %zu frames, %zu points, coverage %.4f, ps_z %.4g\n", since(t), p.seconds,
              p.frames, p.points, p.coverage, p.ps_z_mm);
  return 0;
}

// Dense grid over the same box NLopt searches, at the same cheap fidelity; the best feasible grid
// point and the NLopt result are both verified at full fidelity. Both start from the side the
// main job's screen picks (choose_side; its two simulations are counted for NLopt, not for the
// grid). LTS_GRID_CSV=FILE writes every grid point (and its simulated constraints) to FILE.
int grid(const std::string& part, double pz, const std::vector<std::string>& pairs, std::array<int, 3> n) {
  Setup s;
  setup(s, part, pz);
  const auto& dev = catalog::Catalog::builtin();
  const catalog::Axis* axis = fastest_axis();
  std::FILE* csv = nullptr;
  if (const char* e = std::getenv("LTS_GRID_CSV")) {
    csv = std::fopen(e, "w");
    if (csv) std::fprintf(csv, "pair,side,standoff_mm,tilt_deg,rows,cycle_s,ps_z_mm,coverage,clearance_mm,feasible\n");
  }
  std::printf("pz %.4g mm, coverage >= %.4g, py %s, grid %d x %d x %d (standoff x tilt x rows)\n", pz,
              s.q.coverage_min, s.q.py_mm ? fmt::format("{:.4g} mm", *s.q.py_mm).c_str() : "= ps_x", n[0], n[1], n[2]);
  std::printf("%-44s %-9s %9s %9s %7s %7s %7s %7s %7s\n", "pair", "algorithm", "nlopt_s", "grid_s", "diff_%",
              "nl_sims", "to_1%", "grid", "ratio_%");
  for (const std::string& pr : pairs) {
    const auto colon = pr.find(':');
    optimize::Pair pair{&dev.camera(pr.substr(0, colon)), &dev.lens(pr.substr(colon + 1))};
    optimize::Sizing sz = optimize::size_pair(pair, s.laser, axis, s.part, s.q);
    if (!sz.design) {
      std::printf("%-44s dropped: %s\n", pair.label().c_str(), sz.reason.c_str());
      continue;
    }
    optimize::Evaluator ev{s.full.get(), &s.part, &s.q};
    int side_sims = 0;
    sz.design->side = optimize::choose_side(*sz.design, pair, ev, &side_sims).first;
    // The grid: n standoffs x n tilts x n rows; the frame rate is the camera's limit at the rows
    // (and the axis's), the optimum for each geometry, so the grid needs no fourth dimension.
    const optimize::SearchBox box = optimize::search_box(pair, sz, s.part, s.q);
    // Dense: every grid point is simulated (cheap fidelity); the feasible ones are then verified
    // at full fidelity in order of cycle time until one passes, as lts-design verifies its own.
    int sims = 0;
    std::vector<std::pair<double, optimize::Design>> ok;
    for (int i = 0; i < n[0]; ++i)
      for (int j = 0; j < n[1]; ++j)
        for (int k = 0; k < n[2]; ++k) {
          std::array<double, 4> x{box.lo[0] + (box.hi[0] - box.lo[0]) * i / (n[0] - 1),
                                  box.lo[1] + (box.hi[1] - box.lo[1]) * j / (n[1] - 1),
                                  box.lo[2] + (box.hi[2] - box.lo[2]) * k / (n[2] - 1), 0};
          x[3] = optimize::max_frame_rate_hz(*pair.camera, std::ceil(x[2]));
          optimize::Design d = optimize::design_at(pair, sz, x, s.q);
          if (axis && d.speed_mm_s > axis->max_speed) {
            d.frame_rate_hz *= axis->max_speed / d.speed_mm_s;
            d.speed_mm_s = axis->max_speed;
          }
          const double t = optimize::cycle_time_s(s.part.length_y_mm, d.speed_mm_s, d.accel_mm_s2);
          const optimize::Performance p = ev.evaluate(d, pair, s.q.search, &sims);
          const bool feasible = optimize::check_constraints(p, d, pair, axis, s.q).empty();
          if (feasible) ok.emplace_back(t, d);
          if (csv)
            std::fprintf(csv, "%s,%d,%.3f,%.3f,%d,%.5f,%.5f,%.5f,%.3f,%d\n", pr.c_str(), d.side, d.standoff_mm,
                         d.tilt_deg, d.roi_rows, t, p.ps_z_mm, p.coverage, std::min(p.clearance_mm, 1e6),
                         feasible ? 1 : 0);
        }
    std::stable_sort(ok.begin(), ok.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    double grid_verified = NAN;
    int verified_runs = 0;
    for (const auto& [t, d] : ok) {
      const optimize::Performance pv = ev.evaluate(d, pair, s.q.verify, &sims);
      ++verified_runs;
      if (optimize::check_constraints(pv, d, pair, axis, s.q).empty()) {
        grid_verified = pv.cycle_time_s;
        break;
      }
      if (verified_runs >= 10) break;
    }
    const int dense = sims;  // every grid point, and the verifications
    // NLopt, once per algorithm listed in LTS_NLOPT_ALGORITHMS (default: cobyla), on the same
    // pair, box and fidelity.
    const char* env = std::getenv("LTS_NLOPT_ALGORITHMS");
    std::istringstream algs(env ? env : "cobyla");
    for (std::string alg; std::getline(algs, alg, ',');) {
      optimize::DesignRequest qa = s.q;
      qa.algorithm = alg;
      const optimize::Evaluator eva{s.full.get(), &s.part, &qa};
      const optimize::Candidate c = optimize::refine_pair(pair, sz, axis, eva);
      const double nl = c.feasible ? c.verified->cycle_time_s : NAN;
      const int nl_sims = c.simulations + side_sims;
      // Simulations to come within 1% of the grid: the search's best feasible design (cheap
      // fidelity) first within 1% of the grid's verified best, plus the screen's two and one
      // verification; only when the verified result is within 1% too.
      std::string to1 = "-";
      if (c.feasible && nl <= 1.01 * grid_verified)
        for (const auto& [k, t] : c.search_trace)
          if (t <= 1.01 * grid_verified) {
            to1 = std::to_string(k + side_sims + 1);
            break;
          }
      std::printf("%-44s %-9s %9.4f %9.4f %7.2f %7d %7s %7d %7.2f  (%s, %d evals, %s; grid: %d full-fidelity runs)\n",
                  pair.label().c_str(), alg.c_str(), nl, grid_verified, 100 * (nl - grid_verified) / grid_verified,
                  nl_sims, to1.c_str(), dense, 100.0 * nl_sims / dense,
                  c.feasible ? "feasible" : c.violation.c_str(), c.nlopt_evals, c.nlopt_result.c_str(), verified_runs);
      if (c.feasible)
        std::printf("    nlopt design: standoff %.1f mm, tilt %.2f deg, %d rows, side %+d; ps_z %.4g coverage %.4f\n",
                    c.design.standoff_mm, c.design.tilt_deg, c.design.roi_rows, c.design.side, c.verified->ps_z_mm,
                    c.verified->coverage);
    }
    if (!ok.empty())
      std::printf("    grid best: standoff %.1f mm, tilt %.2f deg, %d rows (%zu feasible points)\n",
                  ok[0].second.standoff_mm, ok[0].second.tilt_deg, ok[0].second.roi_rows, ok.size());
    std::fflush(stdout);
  }
  if (csv) std::fclose(csv);
  return 0;
}

int main_job(const std::string& part, double pz, const std::string& rig) {
  Setup s;
  s.mesh = sim::load_mesh(part);
  optimize::DesignRequest q;
  q.pz_mm = pz;
  q.rig = rig == "dual" ? optimize::Rig::dual : optimize::Rig::single;
  const auto t = clk::now();
  const optimize::DesignReport r = optimize::run_design(s.mesh, catalog::Catalog::builtin(), q);
  std::printf("%s pz %.4g %s: %.1f s wall, %d simulations (search %.1f s, verify %.1f s), %zu ranked, %s\n",
              part.c_str(), pz, rig.c_str(), since(t), r.simulations, r.search_seconds, r.verify_seconds,
              r.ranked.size(), r.ranked.empty() ? r.no_feasible_message.c_str() : "");
  return 0;
}

}  // namespace

// The size stage's closed form with one laser (the widest fan, the default before lasers were
// chosen) against choose_laser over the catalogue's lasers: the same pairs and axes, median of 5.
int lasers(const std::string& part, double pz) {
  Setup s;
  setup(s, part, pz);
  const auto& dev = catalog::Catalog::builtin();
  const optimize::Enumeration en = optimize::enumerate_pairs(dev, s.q);
  const optimize::Devices all = optimize::resolve_devices(dev, s.q);
  auto median_s = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  std::vector<double> one, every;
  int sized_one = 0, sized_every = 0;
  for (int rep = 0; rep < 5; ++rep) {
    auto t = clk::now();
    sized_one = 0;
    for (const optimize::Pair& p : en.pairs)
      sized_one += optimize::choose_laser(p, {s.laser}, all.axes, s.part, s.q).has_value();
    one.push_back(since(t));
    t = clk::now();
    sized_every = 0;
    for (const optimize::Pair& p : en.pairs)
      sized_every += optimize::choose_laser(p, all.lasers, all.axes, s.part, s.q).has_value();
    every.push_back(since(t));
  }
  const double n = static_cast<double>(en.pairs.size());
  fmt::print("pairs {}, axes {}, lasers {}; sized: {} with one laser, {} with the choice\n", en.pairs.size(),
             all.axes.size(), all.lasers.size(), sized_one, sized_every);
  fmt::print("one laser   {:.2f} ms ({:.2f} us a pair)\n", 1e3 * median_s(one), 1e6 * median_s(one) / n);
  fmt::print("choose      {:.2f} ms ({:.2f} us a pair)\n", 1e3 * median_s(every), 1e6 * median_s(every) / n);
  return 0;
}

int main(int argc, char** argv) {
  try {
    const std::string mode = argc > 1 ? argv[1] : "";
    if (mode == "profile" && argc == 6) return profile(argv[2], std::stod(argv[3]), argv[4], argv[5]);
    if (mode == "grid" && argc >= 5) {
      std::vector<std::string> pairs(argv + 4, argv + argc);
      // LTS_GRID_N: points per axis, "N" (N^3) or "NS,NT,NR" (standoff, tilt, rows).
      std::array<int, 3> n{12, 12, 12};
      if (const char* e = std::getenv("LTS_GRID_N")) {
        const std::string v = e;
        if (std::sscanf(v.c_str(), "%d,%d,%d", &n[0], &n[1], &n[2]) != 3) n[0] = n[1] = n[2] = std::atoi(e);
      }
      for (int& k : n) k = std::max(k, 2);
      return grid(argv[2], std::stod(argv[3]), pairs, n);
    }
    if (mode == "main" && argc >= 4) return main_job(argv[2], std::stod(argv[3]), argc > 4 ? argv[4] : "single");
    if (mode == "lasers" && argc == 4) return lasers(argv[2], std::stod(argv[3]));
    std::fprintf(stderr,
                 "usage: bench_design profile PART PZ CAMERA LENS | grid PART PZ CAMERA:LENS... | main PART PZ [single|dual] | "
                 "lasers PART PZ\n");
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_design: %s\n", e.what());
    return 1;
  }
}
