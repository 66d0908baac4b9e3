// The design trade (issue 6): cycle time against the ps_z reached and against the expanded
// uncertainty U of a feature, across the catalogue, for the blade.
//
//   bench_trade [--part examples/blade.obj] [--out out/trade] [--pz 0.015,0.02,0.025,0.03,0.04,0.05]
//               [--coverage 0.95] [--py-factor 5] [--trials 1000] [--threads 2] [--top 10] [--seed 1]
//
// 1. lts::optimize::run_design at each pz of the ladder (built-in catalogue, single rig, coverage
//    of the up-facing surfaces >= 0.95 as examples/blade.toml's [requirements] asks, the request's
//    defaults otherwise, profile spacing py = 5 x pz as lts-design's default, --py-factor 0 for the
//    library's square grid py = ps_x); every ranked design was simulated at full fidelity (verified). No pair
//    reaches pz 0.01 mm on the blade (closed form: best 0.0135 mm), hence the ladder's floor.
// 2. Each verified design's scene (optimize::make_scene) gets a noise model and two features on
//    the root platform's top face, is scanned again at full fidelity and its Monte Carlo
//    uncertainty run (uncertainty::run_uncertainty, JCGM 101).
// 3. out/trade.csv, out/trade.svg (two panels, Pareto fronts marked) and a table on stdout, with the
//    physics checks and the median wall time of each step.
//
// Noise model (the paper, sections 3.5, eqs. 7 and 11, gives the model but no values):
//  - laser line misidentification sigma_l = 0.1 px on v (eq. 7): the accuracy of the gray-gravity
//    / centroid stripe-centre methods; Sun, Liu, Zhou, Optics and Lasers in Engineering 2024,
//    doi:10.1016/j.optlaseng.2024.108060, report < 0.2 px for their method at high image noise.
//  - positioning repeatability (eq. 11), per frame along the motion (rig Y): sigma = R / 2 with R
//    the catalogue axis's +- repeatability of the design's axis (ISO 230-2: R = 4 s, i.e. +- 2 s).
//    Across the motion (X, Z) the data sheets give no random term (guide straightness is
//    systematic), so 0 there.
//  - trigger jitter: 3.5 us = one line time (12.1 us, pco.panda 4.2 manual; Allied Vision's
//    Bigeye manual: "up to 1 line time") as a uniform variable, L / sqrt(12).
// Feature: the blade's root platform top face (CAD z = 20 mm, 20 x 50 mm, the highest face, the
// datum a blade's inspection measures from). The mesh's "platform" group holds all six faces of
// the platform box, so the bench moves the top face's triangles into their own group,
// "platform_top" (geometry unchanged: the optimizer's "up" coverage target is by normal, not by
// group). Offset (plane, tolerance +- 0.05 mm) and flatness (tolerance 0.02 mm).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <tbb/global_control.h>

#include "bench_util.hpp"
#include "lts/catalog/catalog.hpp"
#include "lts/optimize/design.hpp"
#include "lts/sim/mesh.hpp"
#include "lts/sim/simulator.hpp"
#include "lts/uncertainty/uncertainty.hpp"

using namespace lts;
using clk = std::chrono::steady_clock;

namespace {

double since(clk::time_point t) { return std::chrono::duration<double>(clk::now() - t).count(); }

constexpr double kLaserSigmaPx = 0.1;     // see the header: Sun et al. 2024
constexpr double kJitterUs = 12.136 / 3.4641016151377544;  // one line time, uniform: L / sqrt(12)
constexpr double kOffsetTolMm = 0.05;
constexpr double kFlatTolMm = 0.02;
const char* kFeatureGroup = "platform_top";

struct Row {
  std::string pair;
  double pz_target_mm = 0;
  double ps_z_mm = 0;        // verified (full fidelity), p95
  double ps_z_rescan_mm = 0; // this bench's rescan of make_scene, p95 (consistency)
  double cycle_s = 0;
  double coverage = 0;       // verified, of the up-facing surfaces
  double speed_mm_s = 0, frame_rate_hz = 0, standoff_mm = 0, tilt_deg = 0;
  std::string axis_id;
  double axis_sigma_mm = 0;
  double U_mm = 0, u_mm = 0, U_flat_mm = 0, flat_mm = 0;
  double U_pred_mm = 0;      // closed form: 1.96 sigma_l sqrt(sum (n . g_i)^2) / N
  double width_rel_change = 0;  // |w(N) / w(N/2) - 1| of the offset's 95 % interval
  std::size_t trials = 0, points = 0, feature_points = 0;
  bool on_front_psz = false, on_front_U = false, on_front_flat = false;
  double scan_s = 0, mc_s = 0;
};

int split_platform_top(sim::Mesh& m) { return bench::split_top_face(m, "platform", kFeatureGroup); }

// Non-dominated points (smaller x and smaller cycle both better).
std::vector<bool> front(const std::vector<double>& x, const std::vector<double>& y) {
  std::vector<bool> on(x.size(), true);
  for (std::size_t i = 0; i < x.size(); ++i)
    for (std::size_t j = 0; j < x.size(); ++j)
      if (j != i && x[j] <= x[i] && y[j] <= y[i] && (x[j] < x[i] || y[j] < y[i])) {
        on[i] = false;
        break;
      }
  return on;
}

std::string g4(double v) { return fmt::format("{:.4g}", v); }

// Tick values of a log axis over [lo, hi]: 1-2-5 per decade, finer where it spans under about a
// decade.
std::vector<double> log_ticks(double lo, double hi) {
  const bool fine = std::log10(hi / lo) < 1.3;
  std::vector<double> out;
  for (double dec = std::pow(10, std::floor(std::log10(lo))); dec <= hi; dec *= 10)
    for (double m : fine ? std::vector<double>{1, 1.5, 2, 3, 5, 7} : std::vector<double>{1, 2, 5})
      if (const double v = dec * m; v >= lo * 0.999 && v <= hi * 1.001) out.push_back(v);
  return out;
}

// Spearman's rank correlation: Pearson's of the average ranks (ties share their mean rank).
double spearman(const std::vector<double>& x, const std::vector<double>& y) {
  auto ranks = [](const std::vector<double>& v) {
    std::vector<std::size_t> o(v.size());
    for (std::size_t i = 0; i < o.size(); ++i) o[i] = i;
    std::sort(o.begin(), o.end(), [&](std::size_t a, std::size_t b) { return v[a] < v[b]; });
    std::vector<double> rk(v.size());
    for (std::size_t i = 0; i < o.size();) {
      std::size_t j = i;
      while (j + 1 < o.size() && v[o[j + 1]] == v[o[i]]) ++j;
      for (std::size_t t = i; t <= j; ++t) rk[o[t]] = 0.5 * double(i + j);
      i = j + 1;
    }
    return rk;
  };
  if (x.size() < 3 || x.size() != y.size()) return 0;
  const std::vector<double> rx = ranks(x), ry = ranks(y);
  const double n = double(x.size()), m = (n - 1) / 2;
  double sxy = 0, sxx = 0, syy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxy += (rx[i] - m) * (ry[i] - m);
    sxx += (rx[i] - m) * (rx[i] - m);
    syy += (ry[i] - m) * (ry[i] - m);
  }
  return sxx > 0 && syy > 0 ? sxy / std::sqrt(sxx * syy) : 0;
}

// One log-log panel at (ox, oy) of size w x h.
std::string panel(double ox, double oy, double w, double h, const std::vector<double>& xs,
                  const std::vector<double>& ys, const std::vector<bool>& on, const std::vector<std::string>& tags,
                  const std::vector<int>& level, const std::vector<std::string>& tips, const std::string& title,
                  const std::string& xlabel, const std::vector<std::string>& colours) {
  const double L = 70, R = 15, T = 30, B = 45;
  double x0 = 1e300, x1 = 0, y0 = 1e300, y1 = 0;
  for (std::size_t i = 0; i < xs.size(); ++i) {
    if (!(xs[i] > 0) || !(ys[i] > 0)) continue;
    x0 = std::min(x0, xs[i]), x1 = std::max(x1, xs[i]);
    y0 = std::min(y0, ys[i]), y1 = std::max(y1, ys[i]);
  }
  if (!(x1 > 0)) x0 = 0.01, x1 = 0.1, y0 = 0.1, y1 = 10;
  auto lo = [](double v) { return std::pow(10, std::floor(std::log10(v) * 4 - 0.2) / 4); };
  auto hi = [](double v) { return std::pow(10, std::ceil(std::log10(v) * 4 + 0.2) / 4); };
  x0 = lo(x0), x1 = hi(x1), y0 = lo(y0), y1 = hi(y1);
  auto X = [&](double v) { return ox + L + (std::log10(v / x0)) / std::log10(x1 / x0) * (w - L - R); };
  auto Y = [&](double v) { return oy + h - B - std::log10(v / y0) / std::log10(y1 / y0) * (h - T - B); };
  std::string s;
  s += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" text-anchor=\"middle\" font-size=\"14\">{}</text>\n", ox + w / 2,
                   oy + 20, title);
  s += fmt::format("<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"{:.1f}\" height=\"{:.1f}\" fill=\"none\" stroke=\"black\"/>\n",
                   ox + L, oy + T, w - L - R, h - T - B);
  for (double v : log_ticks(x0, x1))
    s += fmt::format("<line x1=\"{0:.1f}\" y1=\"{1:.1f}\" x2=\"{0:.1f}\" y2=\"{2:.1f}\" stroke=\"#ddd\"/>"
                     "<text x=\"{0:.1f}\" y=\"{3:.1f}\" text-anchor=\"middle\">{4}</text>\n",
                     X(v), oy + T, oy + h - B, oy + h - B + 15, g4(v));
  for (double v : log_ticks(y0, y1))
    s += fmt::format("<line x1=\"{0:.1f}\" y1=\"{1:.1f}\" x2=\"{2:.1f}\" y2=\"{1:.1f}\" stroke=\"#ddd\"/>"
                     "<text x=\"{3:.1f}\" y=\"{4:.1f}\" text-anchor=\"end\">{5}</text>\n",
                     ox + L, Y(v), ox + w - R, ox + L - 5, Y(v) + 4, g4(v));
  s += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" text-anchor=\"middle\">{}</text>\n", ox + (L + w - R) / 2,
                   oy + h - 10, xlabel);
  s += fmt::format("<text x=\"{0:.1f}\" y=\"{1:.1f}\" text-anchor=\"middle\" transform=\"rotate(-90 {0:.1f} "
                   "{1:.1f})\">cycle time (s, log)</text>\n",
                   ox + 16, oy + (T + h - B) / 2);
  // The front as a staircase through its points (sorted by x).
  std::vector<std::size_t> f;
  for (std::size_t i = 0; i < xs.size(); ++i)
    if (on[i] && xs[i] > 0 && ys[i] > 0) f.push_back(i);
  std::sort(f.begin(), f.end(), [&](std::size_t a, std::size_t b) { return xs[a] < xs[b]; });
  if (!f.empty()) {
    std::string d = fmt::format("M{:.1f},{:.1f}", X(xs[f[0]]), Y(ys[f[0]]));
    for (std::size_t k = 1; k < f.size(); ++k)
      d += fmt::format(" H{:.1f} V{:.1f}", X(xs[f[k]]), Y(ys[f[k]]));
    s += fmt::format("<path d=\"{}\" fill=\"none\" stroke=\"#d62728\" stroke-width=\"1.5\"/>\n", d);
  }
  // Points that land on the same spot (the same camera behind lenses of one focal length give the
  // same design) share one label: their tags joined by commas.
  std::vector<std::string> label(xs.size());
  std::vector<int> owner(xs.size(), -1);
  for (std::size_t i = 0; i < xs.size(); ++i) {
    if (!(xs[i] > 0) || !(ys[i] > 0)) continue;
    for (std::size_t j = 0; j < i && owner[i] < 0; ++j)
      if (owner[j] < 0 && xs[j] > 0 && ys[j] > 0 && std::abs(X(xs[i]) - X(xs[j])) < 1.5 &&
          std::abs(Y(ys[i]) - Y(ys[j])) < 1.5)
        owner[i] = static_cast<int>(j);
    std::string& l = label[owner[i] < 0 ? i : static_cast<std::size_t>(owner[i])];
    if (("," + l + ",").find("," + tags[i] + ",") == std::string::npos) l += (l.empty() ? "" : ",") + tags[i];
  }
  for (std::size_t i = 0; i < xs.size(); ++i) {
    if (!(xs[i] > 0) || !(ys[i] > 0)) continue;
    const std::string& c = colours[static_cast<std::size_t>(level[i]) % colours.size()];
    s += fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"{}\" fill=\"{}\" stroke=\"{}\" stroke-width=\"{}\">"
                     "<title>{}</title></circle>",
                     X(xs[i]), Y(ys[i]), on[i] ? 5 : 3.5, c, on[i] ? "#d62728" : "none", on[i] ? 2 : 0, tips[i]);
  }
  // Labels after every point, so none is hidden under a later circle; alternately right and left
  // of the point, so neighbours' labels overlap less.
  int side = 0;
  for (std::size_t i = 0; i < xs.size(); ++i) {
    if (label[i].empty() || owner[i] >= 0) continue;
    const bool left = (side++ % 2) == 1;
    s += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" font-size=\"9\" fill=\"#333\" text-anchor=\"{}\">{}</text>\n",
                     X(xs[i]) + (left ? -6 : 6), Y(ys[i]) + (left ? 10 : -4), left ? "end" : "start", label[i]);
  }
  return s;
}

std::string tag_of(std::size_t k) {
  std::string t;
  do {
    t.insert(t.begin(), static_cast<char>('A' + k % 26));
    k /= 26;
  } while (k-- > 0);
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  std::filesystem::path part_path = std::filesystem::path(LTS_SOURCE_DIR) / "examples/blade.obj";
  std::filesystem::path out_dir = "out/trade";
  std::vector<double> ladder{0.015, 0.02, 0.025, 0.03, 0.04, 0.05};
  double coverage_min = 0.95;  // examples/blade.toml [requirements] coverage
  double py_factor = 5;        // py = 5 x pz: lts-design's default (apps/lts_design_main.cpp); 0: py = ps_x
  std::size_t trials = 1000;
  int threads = 2, top = 10;
  std::uint64_t seed = 1;
  CLI::App app{"bench_trade: the design trade, cycle time against ps_z and the expanded uncertainty U"};
  app.add_option("--part", part_path, "part mesh")->capture_default_str();
  app.add_option("--out", out_dir, "output folder")->capture_default_str();
  app.add_option("--pz", ladder, "the pz ladder, mm, comma separated")->delimiter(',')->capture_default_str();
  app.add_option("--coverage", coverage_min, "least coverage")->capture_default_str();
  app.add_option("--py-factor", py_factor, "py = this x pz (0: py = ps_x)")->capture_default_str();
  app.add_option("--trials", trials, "Monte Carlo trials")->capture_default_str();
  app.add_option("--threads", threads, "worker threads")->capture_default_str();
  app.add_option("--top", top, "designs per pz")->capture_default_str();
  app.add_option("--seed", seed, "seed")->capture_default_str();
  if (auto status = lts::apps::parse_command_line(app, argc, argv, "bench_trade")) return *status;
  std::sort(ladder.begin(), ladder.end());
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(std::max(1, threads)));
  const auto t_all = clk::now();

  sim::Mesh mesh = sim::load_mesh(part_path);
  const int moved = split_platform_top(mesh);
  if (moved == 0) {
    std::fprintf(stderr, "bench_trade: %s has no 'platform' group with a top face\n", part_path.string().c_str());
    return 1;
  }
  {
    double area = 0;
    const int g = mesh.group_index(kFeatureGroup);
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
      if (mesh.group_of_triangle[t] == g) area += mesh.triangle_area_mm2(static_cast<int>(t));
    std::printf("feature face: %d triangles of 'platform' moved to '%s' (%.0f mm^2)\n", moved, kFeatureGroup, area);
  }
  const catalog::Catalog& devices = catalog::Catalog::builtin();
  std::map<std::string, const catalog::Axis*> axes;
  for (const auto& a : devices.axes()) axes[a.id] = &a;

  std::vector<Row> rows;
  std::vector<double> t_design, t_scan, t_mc, t_model;
  std::unique_ptr<sim::Simulator> mc_sim;  // the regrouped part at the optimizer's placement
  sim::Placement mc_place;
  std::vector<std::pair<std::size_t, double>> first_widths;
  for (double pz : ladder) {
    optimize::DesignRequest q;
    q.pz_mm = pz;
    q.coverage_min = coverage_min;
    if (py_factor > 0) q.py_mm = py_factor * pz;
    q.top = top;
    q.seed = seed;
    q.threads = threads;
    const auto t0 = clk::now();
    const optimize::DesignReport rep = optimize::run_design(mesh, devices, q);
    t_design.push_back(since(t0));
    std::printf("pz %.4g mm: run_design %.1f s, %d pairs sized, %d refined, %d simulations, %zu ranked, %zu "
                "infeasible%s%s\n",
                pz, t_design.back(), rep.pairs_sized, rep.pairs_refined, rep.simulations, rep.ranked.size(),
                rep.infeasible.size(), rep.no_feasible_message.empty() ? "" : ": ", rep.no_feasible_message.c_str());
    std::fflush(stdout);
    const sim::Placement& pl = rep.part.placement;
    if (!mc_sim || pl.translate_mm != mc_place.translate_mm || pl.rotate_deg != mc_place.rotate_deg ||
        pl.scale != mc_place.scale) {
      mc_sim = std::make_unique<sim::Simulator>(mesh, pl, std::vector<sim::Mesh>{}, optimize::coverage_spec(q), threads);
      mc_place = pl;
    }
    for (const optimize::Candidate& c : rep.ranked) {
      if (!c.verified) continue;
      Row r;
      r.pair = c.pair.label();
      r.pz_target_mm = pz;
      r.ps_z_mm = c.verified->ps_z_mm;
      r.cycle_s = c.verified->cycle_time_s;
      r.coverage = c.verified->coverage;
      r.points = c.verified->points;
      r.speed_mm_s = c.design.speed_mm_s;
      r.frame_rate_hz = c.design.frame_rate_hz;
      r.standoff_mm = c.design.standoff_mm;
      r.tilt_deg = c.design.tilt_deg;
      r.axis_id = c.design.axis_id;
      const auto ax = axes.find(c.design.axis_id);
      r.axis_sigma_mm = ax != axes.end() ? ax->second->repeatability / 2 : 0;

      sim::Scene scene = optimize::make_scene(c.design, c.pair, rep.part, q, part_path);
      scene.noise.laser_sigma_px = kLaserSigmaPx;
      scene.noise.position_sigma_mm = Eigen::Vector3d(0, r.axis_sigma_mm, 0);
      scene.noise.sync_jitter_us = kJitterUs;
      scene.noise.seed = seed;
      sim::FeatureSpec off;
      off.name = "platform top offset";
      off.kind = "plane";
      off.group = kFeatureGroup;
      off.tolerance_mm = kOffsetTolMm;
      sim::FeatureSpec flat = off;
      flat.name = "platform top flatness";
      flat.kind = "flatness";
      flat.tolerance_mm = kFlatTolMm;
      scene.features = {off, flat};

      const sim::ScanSetup setup = sim::scan_setup(scene, *mc_sim);
      const auto& cams = setup.cameras;
      const auto& laser = setup.laser;
      const auto& traj = setup.trajectory;
      sim::ScanOptions so;
      so.coverage = false;
      so.clearance = false;
      auto t1 = clk::now();
      const sim::ScanResult scan = mc_sim->scan(cams, laser, traj, scene.housing, so);
      r.scan_s = since(t1);
      t_scan.push_back(r.scan_s);
      r.ps_z_rescan_mm = scan.metrics.ps_z_mm.p95;

      // Closed-form check of the offset's uncertainty from the linearised point model (the same
      // Jacobians the trials use): offset = n . (centroid - p_ref), so with only the per-point v
      // noise acting along n (the per-frame terms here move the points along Y, in the face's
      // plane), u = sigma_l sqrt(sum (n . g_i)^2) / N.
      t1 = clk::now();
      const uncertainty::PointModel pm = uncertainty::make_point_model(*mc_sim, scan, scene.part, cams, laser, traj);
      t_model.push_back(since(t1));
      const int g = mesh.group_index(kFeatureGroup);
      double s2 = 0;
      std::size_t n = 0;
      for (std::size_t i = 0; i < pm.ideal_mm.size(); ++i)
        if (pm.group[i] == g) {
          s2 += std::pow(pm.dp_dv_mm[i].z(), 2);  // CAD normal of the face: +Z
          ++n;
        }
      r.feature_points = n;
      r.U_pred_mm = n > 0 ? 1.959964 * kLaserSigmaPx * std::sqrt(s2) / double(n) : 0;

      uncertainty::McOptions mo;
      mo.trials = trials;
      mo.seed = seed;
      mo.threads = threads;
      mo.sample_std_trials = 0;
      t1 = clk::now();
      const uncertainty::UncertaintyResult ur = uncertainty::run_uncertainty(*mc_sim, scan, cams, laser, traj, scene, mo);
      r.mc_s = since(t1);
      t_mc.push_back(r.mc_s);
      r.trials = ur.trials;
      const uncertainty::FeatureUncertainty& fo = ur.features[0];
      const uncertainty::FeatureUncertainty& ff = ur.features[1];
      if (!fo.ok) {
        std::printf("  %s: offset not computed: %s\n", r.pair.c_str(), fo.reason.c_str());
        continue;
      }
      r.U_mm = fo.U_mm;
      r.u_mm = fo.stats.u_mm;
      r.feature_points = fo.n_points;
      r.U_flat_mm = ff.ok ? ff.U_mm : 0;
      r.flat_mm = ff.ok ? ff.stats.estimate_mm : 0;
      const auto& w = ur.width_vs_trials;
      if (w.size() >= 2) {
        double wh = 0;
        for (const auto& [nt, wt] : w)
          if (nt * 2 <= w.back().first) wh = wt;
        r.width_rel_change = wh > 0 ? std::abs(w.back().second / wh - 1) : 0;
      }
      if (first_widths.empty()) first_widths = w;
      std::printf("  %-48s ps_z %.4g (rescan %.4g) mm, cycle %.3f s, %zu points (%zu on the face), U %.3g um "
                  "(closed form %.3g), flatness %.3g +- %.3g um; scan %.2f s, MC %.2f s\n",
                  r.pair.c_str(), r.ps_z_mm, r.ps_z_rescan_mm, r.cycle_s, r.points, r.feature_points, r.U_mm * 1e3,
                  r.U_pred_mm * 1e3, r.flat_mm * 1e3, r.U_flat_mm * 1e3, r.scan_s, r.mc_s);
      std::fflush(stdout);
      rows.push_back(r);
    }
  }

  // Pareto fronts over every verified design of every level.
  {
    std::vector<double> psz, U, Uf, cyc;
    for (const Row& r : rows)
      psz.push_back(r.ps_z_mm), U.push_back(r.U_mm), Uf.push_back(r.U_flat_mm), cyc.push_back(r.cycle_s);
    const std::vector<bool> f1 = front(psz, cyc), f2 = front(U, cyc), f3 = front(Uf, cyc);
    for (std::size_t i = 0; i < rows.size(); ++i)
      rows[i].on_front_psz = f1[i], rows[i].on_front_U = f2[i], rows[i].on_front_flat = f3[i];
  }

  // Tags: one letter per pair.
  std::map<std::string, std::string> tag;
  {
    std::vector<std::string> pairs;
    for (const Row& r : rows)
      if (!tag.count(r.pair)) tag[r.pair] = "", pairs.push_back(r.pair);
    for (std::size_t k = 0; k < pairs.size(); ++k) tag[pairs[k]] = tag_of(k);
  }

  // Table.
  std::printf("\n%-4s %-48s %8s %9s %9s %9s %9s %9s %9s %7s %8s %s\n", "tag", "pair", "pz_mm", "ps_z_mm", "cycle_s",
              "U_um", "Upred_um", "Uflat_um", "flat_um", "trials", "face_pts", "front(psz,U,flat)");
  for (const Row& r : rows)
    std::printf("%-4s %-48s %8.4g %9.4g %9.4g %9.3g %9.3g %9.3g %9.3g %7zu %8zu %s%s%s\n", tag[r.pair].c_str(),
                r.pair.c_str(), r.pz_target_mm, r.ps_z_mm, r.cycle_s, r.U_mm * 1e3, r.U_pred_mm * 1e3,
                r.U_flat_mm * 1e3, r.flat_mm * 1e3, r.trials, r.feature_points, r.on_front_psz ? "P" : "-",
                r.on_front_U ? "U" : "-", r.on_front_flat ? "F" : "-");

  // Physics checks.
  std::printf("\nchecks:\n");
  int fails = 0;
  {
    // 1. Finer pz never gives a shorter cycle at the front: the best verified cycle per level is
    //    non-increasing as pz coarsens.
    std::map<double, double> best;
    for (const Row& r : rows)
      if (!best.count(r.pz_target_mm) || r.cycle_s < best[r.pz_target_mm]) best[r.pz_target_mm] = r.cycle_s;
    double prev = 1e300;
    bool ok = true;
    std::string seq;
    for (const auto& [pz, cyc] : best) {
      seq += fmt::format(" {}:{:.4g}s", pz, cyc);
      if (cyc > prev * (1 + 1e-9)) ok = false;
      prev = cyc;
    }
    std::printf("  [%s] best cycle per pz level non-increasing as pz coarsens:%s\n", ok ? "ok" : "FAIL", seq.c_str());
    fails += !ok;
    // 2. Every design meets its pz (ps_z <= pz), and the rescan of make_scene reproduces the
    //    verified ps_z (same scene, same simulator).
    double worst = 0, dev = 0;
    for (const Row& r : rows) {
      worst = std::max(worst, r.ps_z_mm / r.pz_target_mm);
      dev = std::max(dev, std::abs(r.ps_z_rescan_mm / r.ps_z_mm - 1));
    }
    std::printf("  [%s] ps_z <= pz for every verified design (max ps_z / pz = %.4f)\n", worst <= 1 + 1e-9 ? "ok" : "FAIL",
                worst);
    fails += !(worst <= 1 + 1e-9);
    std::printf("  [%s] bench rescan reproduces the verified ps_z p95 (max relative deviation %.2g)\n",
                dev < 0.01 ? "ok" : "FAIL", dev);
    fails += !(dev < 0.01);
    // 3. U against the closed form 1.96 sigma_l sqrt(sum (n.g)^2) / N (and u against it / 1.96).
    //    Over M trials, the symmetric 95 % half-width of a normal has a relative standard error of
    //    sqrt(0.011875 / M) / (phi(1.96) 1.96) = 0.951 / sqrt(M) (quantile variances, Cramer), the
    //    standard deviation 1 / sqrt(2 (M - 1)): allow 3 of each. Every design uses the same seed,
    //    so the ratios share their Monte Carlo error.
    double rmax = 0, rmin = 1e300, qmax = 0, qmin = 1e300;
    for (const Row& r : rows)
      if (r.U_pred_mm > 0) {
        rmax = std::max(rmax, r.U_mm / r.U_pred_mm), rmin = std::min(rmin, r.U_mm / r.U_pred_mm);
        const double up = r.U_pred_mm / 1.959964;
        qmax = std::max(qmax, r.u_mm / up), qmin = std::min(qmin, r.u_mm / up);
      }
    const double M = rows.empty() ? 1 : double(rows[0].trials);
    const double tolU = 3 * 0.951 / std::sqrt(M), tolu = 3 / std::sqrt(2 * (M - 1));
    const bool ok3 = rows.empty() || (rmin > 1 - tolU && rmax < 1 + tolU && qmin > 1 - tolu && qmax < 1 + tolu);
    std::printf("  [%s] offset U / closed form in [%.3f, %.3f] (allowed 1 +- %.3f), u / closed form in [%.3f, %.3f] "
                "(allowed 1 +- %.3f), %.0f trials\n",
                ok3 ? "ok" : "FAIL", rmin, rmax, tolU, qmin, qmax, tolu, M);
    fails += !ok3;
    // 4. U grows with ps_z at fixed point count: U sqrt(N) / ps_z = 1.96 sigma_l x (rms height per
    //    pixel / ps_z); its spread across designs, and Spearman's rank correlation of U sqrt(N) with ps_z.
    std::vector<double> a, b, k;
    for (const Row& r : rows)
      if (r.feature_points > 0) {
        a.push_back(r.ps_z_mm);
        b.push_back(r.U_mm * std::sqrt(double(r.feature_points)));
        k.push_back(b.back() / (1.959964 * kLaserSigmaPx * r.ps_z_mm));
      }
    std::vector<double> u;
    for (const Row& r : rows)
      if (r.feature_points > 0) u.push_back(r.U_mm);
    const double rho = spearman(a, b), rho_plain = spearman(a, u);
    const bool ok4 = a.size() < 3 || rho > 0.5;
    std::printf("  [%s] U sqrt(N) rises with ps_z: Spearman rho = %.3f over %zu designs; U sqrt(N) / (1.96 sigma_l "
                "ps_z) median %.3f, range [%.3f, %.3f]; U itself against ps_z: rho = %.3f\n",
                ok4 ? "ok" : "FAIL", rho, a.size(), k.empty() ? 0.0 : bench::median(k),
                k.empty() ? 0.0 : *std::min_element(k.begin(), k.end()),
                k.empty() ? 0.0 : *std::max_element(k.begin(), k.end()), rho_plain);
    fails += !ok4;
    // 5. Interval-width convergence: |w(M) / w(M/2) - 1| of the offset's 95 % interval.
    std::vector<double> wc;
    for (const Row& r : rows) wc.push_back(r.width_rel_change);
    if (!wc.empty())
      std::printf("  [info] 95 %% interval width, |w(M)/w(<=M/2) - 1|: median %.3f, max %.3f over %zu designs\n",
                  bench::median(wc), *std::max_element(wc.begin(), wc.end()), wc.size());
    std::string ws;
    for (const auto& [nt, wt] : first_widths) ws += fmt::format(" {}:{:.3g}um", nt, wt * 1e3);
    if (!ws.empty()) std::printf("  [info] first design, offset interval width vs trials:%s\n", ws.c_str());
  }
  std::printf("\nwall time medians: run_design %.1f s per pz level (total %.1f s over %zu levels); rescan %.2f s, "
              "point model %.2f s, Monte Carlo (%zu trials) %.2f s per design (%zu designs); whole run %.1f s\n",
              t_design.empty() ? 0 : bench::median(t_design),
              [&] { double s = 0; for (double v : t_design) s += v; return s; }(), t_design.size(),
              t_scan.empty() ? 0 : bench::median(t_scan), t_model.empty() ? 0 : bench::median(t_model), trials,
              t_mc.empty() ? 0 : bench::median(t_mc), rows.size(), since(t_all));

  // CSV and SVG.
  std::filesystem::create_directories(out_dir);
  {
    std::string csv =
        "pair,tag,pz_target_mm,ps_z_p95_mm,cycle_time_s,coverage,U_mm,u_mm,U_closed_form_mm,flatness_mm,U_flatness_mm,trials,"
        "points,face_points,standoff_mm,tilt_deg,frame_rate_hz,speed_mm_s,axis,axis_sigma_mm,front_ps_z,front_U,"
        "front_U_flatness\n";
    for (const Row& r : rows)
      csv += fmt::format("\"{}\",{},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{},{},{},{:.6g},{:.6g},"
                         "{:.6g},{:.6g},{},{:.6g},{},{},{}\n",
                         r.pair, tag[r.pair], r.pz_target_mm, r.ps_z_mm, r.cycle_s, r.coverage, r.U_mm, r.u_mm, r.U_pred_mm,
                         r.flat_mm, r.U_flat_mm, r.trials, r.points, r.feature_points, r.standoff_mm, r.tilt_deg,
                         r.frame_rate_hz, r.speed_mm_s, r.axis_id, r.axis_sigma_mm, r.on_front_psz ? 1 : 0,
                         r.on_front_U ? 1 : 0, r.on_front_flat ? 1 : 0);
    const auto p = out_dir / "trade.csv";
    std::ofstream(p.string() + ".tmp") << csv;
    std::filesystem::rename(p.string() + ".tmp", p);
  }
  {
    const std::vector<std::string> colours{"#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"};
    std::vector<double> psz, U, Uf, cyc;
    std::vector<bool> f1, f2, f3;
    std::vector<std::string> tags, tips;
    std::vector<int> level;
    for (const Row& r : rows) {
      psz.push_back(r.ps_z_mm), U.push_back(r.U_mm * 1e3), Uf.push_back(r.U_flat_mm * 1e3), cyc.push_back(r.cycle_s);
      f1.push_back(r.on_front_psz), f2.push_back(r.on_front_U), f3.push_back(r.on_front_flat);
      tags.push_back(tag[r.pair]);
      tips.push_back(fmt::format("{} [{}]: pz {} mm, ps_z {} mm, cycle {:.4g} s, U {:.3g} um", r.pair, tag[r.pair],
                                 g4(r.pz_target_mm), g4(r.ps_z_mm), r.cycle_s, r.U_mm * 1e3));
      level.push_back(static_cast<int>(std::lower_bound(ladder.begin(), ladder.end(), r.pz_target_mm) - ladder.begin()));
    }
    const double W = 1500, PH = 460;
    std::vector<std::pair<std::string, std::string>> tp(tag.begin(), tag.end());  // (pair, tag)
    std::sort(tp.begin(), tp.end(), [](const auto& a, const auto& b) {
      return a.second.size() != b.second.size() ? a.second.size() < b.second.size() : a.second < b.second;
    });
    std::vector<std::string> legend;
    for (const auto& [pair, t] : tp) legend.push_back(t + " = " + pair);
    const int lcols = 4;
    const double H = PH + 60 + 16.0 * double((legend.size() + lcols - 1) / lcols);
    std::string s = fmt::format("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{0}\" height=\"{1}\" viewBox=\"0 0 "
                                "{0} {1}\" font-family=\"sans-serif\" font-size=\"11\">\n"
                                "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
                                W, H);
    s += fmt::format("<text x=\"{}\" y=\"18\" text-anchor=\"middle\" font-size=\"15\">The design trade, {}: verified "
                     "designs at pz {} mm, coverage >= {} (red: Pareto front)</text>\n",
                     W / 2, part_path.filename().string(), [&] {
                       std::string l;
                       for (double v : ladder) l += (l.empty() ? "" : ", ") + g4(v);
                       return l;
                     }(),
                     coverage_min);
    s += panel(0, 25, W / 3, PH, psz, cyc, f1, tags, level, tips, "cycle time against ps_z reached",
               "ps_z reached, p95 (mm, log)", colours);
    s += panel(W / 3, 25, W / 3, PH, U, cyc, f2, tags, level, tips, "against U of the platform-top offset",
               "U, 95 % expanded uncertainty (um, log)", colours);
    s += panel(2 * W / 3, 25, W / 3, PH, Uf, cyc, f3, tags, level, tips, "against U of the platform-top flatness",
               "U, 95 % expanded uncertainty (um, log)", colours);
    double lx = 70;
    for (std::size_t k = 0; k < ladder.size(); ++k) {
      s += fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"4\" fill=\"{}\"/><text x=\"{:.1f}\" y=\"{:.1f}\">pz {} "
                       "mm</text>\n",
                       lx, PH + 38, colours[k % colours.size()], lx + 8, PH + 42, g4(ladder[k]));
      lx += 110;
    }
    s += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\">noise: sigma_l {} px, axis R/2 along Y, jitter {:.2g} us; {} "
                     "trials; py = {}</text>\n",
                     lx + 10, PH + 42, kLaserSigmaPx, kJitterUs, trials,
                     py_factor > 0 ? fmt::format("{} pz", py_factor) : std::string("ps_x"));
    for (std::size_t k = 0; k < legend.size(); ++k)
      s += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" font-size=\"10\">{}</text>\n", 20 + (W - 40) / lcols * double(k % lcols),
                       PH + 62 + 16.0 * double(k / lcols), legend[k]);
    s += "</svg>\n";
    const auto p = out_dir / "trade.svg";
    std::ofstream(p.string() + ".tmp") << s;
    std::filesystem::rename(p.string() + ".tmp", p);
  }
  std::printf("wrote %s and %s\n", (out_dir / "trade.csv").string().c_str(), (out_dir / "trade.svg").string().c_str());
  return fails == 0 ? 0 : 3;
}
