// bench_speckle: the stripe image's speckle ([stripe] speckle = true; DESIGN.md "Speckle
// simulation") with one 2D screen per strip of columns (the default) against the earlier
// independent 1D screen per column, side by side in one run on one scene (default:
// examples/plate.toml), the lens at --f-number, the line --line-width-mm wide, its peak at half
// the well (as bench_noise_models' rendered stripe):
//   cost   sim::detect_lines with the speckle off, 1D and 2D, alternating in each of --repeats
//          rounds: wall and process CPU seconds per frame (medians), the ratios to the 1D screen;
//   truth  per model, the height error the detected line leaves in the cloud (measured minus ideal
//          Z, part frame): its spread per point, the speckle's share sqrt(sd_on^2 - sd_off^2), the
//          physics model's Dorsch sigma_z at the same points (Simulator::stripe_sigma, C = 1, the
//          peak detector's part removed by an SNR of 1e12), and the spread over the frames of each
//          profile's mean height (a feature fitted over the profile's columns; the frames see
//          independent surface, 0.2 mm apart), beside what independent columns would give,
//          sd_point / sqrt(columns per profile).
//
//   build/bin/bench_speckle [--scene examples/plate.toml] [--threads 2] [--repeats 3]
//        [--f-number 4] [--line-width-mm 0.1] [--wavelength-nm 660] [--peak cog|gauss|zero]
//        [--exposure-us T (the scene's light budget at T instead of half the well)]
// The 2D screen twice: its default grid (at most 4 x 4 samples per pixel while the speckle is at
// least half a pixel) and the exact one (StripeSpec::speckle_exact_grid), to measure what the
// default's coarser grid leaves.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <tbb/global_control.h>

#include "bench_util.hpp"
#include "lts/catalog/catalog.hpp"
#include "lts/sim/scene.hpp"
#include "lts/sim/simulator.hpp"
#include "lts/sim/stripe_image.hpp"

namespace {
using namespace lts;
using clk = std::chrono::steady_clock;
double since(clk::time_point t) { return std::chrono::duration<double>(clk::now() - t).count(); }

struct Spread {
  double sd = 0, n = 0, robust = 0;  // robust: 1.4826 x the median absolute deviation
};
Spread spread(const std::vector<double>& x) {
  double s = 0, s2 = 0, n = 0;
  for (double e : x)
    if (std::isfinite(e)) s += e, s2 += e * e, ++n;
  if (n < 2) return {};
  const double m = s / n;
  std::vector<double> f;
  for (double e : x)
    if (std::isfinite(e)) f.push_back(e);
  const double med = bench::median(f);
  for (double& e : f) e = std::abs(e - med);
  return {std::sqrt(std::max(0.0, s2 / n - m * m)), n, 1.4826 * bench::median(f)};
}
}  // namespace

int main(int argc, char** argv) {
  std::string scene_path = std::string(LTS_SOURCE_DIR) + "/examples/plate.toml";
  int threads = 2, repeats = 3;
  double f_number = 4, line_width = 0.1, wavelength = 660, exposure_us = 0;
  std::string peak = "cog";
  CLI::App app{"bench_speckle: the stripe image's 2D speckle screen against the 1D one per column"};
  bench::add_run_options(app, scene_path, threads, &repeats);
  app.add_option("--f-number", f_number, "the lens' F-number")->capture_default_str();
  bench::add_line_options(app, wavelength, line_width, peak);
  app.add_option("--exposure-us", exposure_us, "the scene's light budget at this exposure instead of half the well");
  if (auto status = lts::apps::parse_command_line(app, argc, argv, "bench_speckle")) return *status;
  const auto detector = calc::peak_detector_from_name(peak);
  if (!detector) { std::fprintf(stderr, "bench_speckle: --peak %s is not cog, gauss or zero\n", peak.c_str()); return 2; }
  tbb::global_control control(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
  const sim::Scene scene = sim::read_scene(scene_path, catalog::Catalog::builtin());
  const sim::PreparedScene p = sim::prepare_scene(scene, threads);
  sim::ScanOptions so;
  so.coverage = false;
  so.clearance = false;
  const sim::ScanResult res = p.simulator->scan(p.cameras, p.laser, p.trajectory, scene.housing, so);

  sim::StripeSpec stripe = sim::stripe_spec(scene, catalog::Catalog::builtin());
  stripe.laser.line_width_mm = line_width;
  stripe.laser.width_vs_distance.clear();
  stripe.laser.wavelength_nm = wavelength;
  for (auto& c : stripe.cameras) c.f_number = f_number;
  if (!stripe.cameras.empty()) stripe.peak_electrons = 0.5 * stripe.cameras[0].full_well_e;
  if (exposure_us > 0) stripe.peak_electrons = 0, stripe.exposure_us = exposure_us;  // the light budget

  struct Model {
    std::string name;
    sim::StripeSpec spec;
    std::vector<double> wall, cpu;
    std::vector<double> v;
  };
  std::vector<Model> models(4);
  models[0].name = "speckle off";
  models[0].spec = stripe;
  models[1].name = "1D screen per column";
  models[1].spec = stripe;
  models[1].spec.speckle = true;
  models[1].spec.speckle_model = sim::SpeckleModel::column_1d;
  models[2].name = "2D screen per strip";
  models[2].spec = stripe;
  models[2].spec.speckle = true;
  models[2].spec.speckle_model = sim::SpeckleModel::screen_2d;
  models[3].name = "2D, exact grid";
  models[3].spec = models[2].spec;
  models[3].spec.speckle_exact_grid = true;
  for (int r = 0; r < repeats; ++r)
    for (Model& m : models) {
      const auto t0 = clk::now();
      const double c0 = bench::process_cpu_seconds();
      m.v = sim::detect_lines(res, p.cameras, p.laser, p.trajectory, *p.simulator, m.spec, *detector, 1);
      m.wall.push_back(since(t0));
      m.cpu.push_back(bench::process_cpu_seconds() - c0);
    }
  const double frames = static_cast<double>(res.metrics.frames);
  const double per_profile = static_cast<double>(res.observations.size()) / std::max(1.0, frames);
  fmt::print("bench_speckle: {} ({} frames, {} points, {:.0f} columns per profile), N {:g}, line {:g} mm, {:g} nm, "
             "{} peak, {} threads, {} rounds\n",
             scene_path, res.metrics.frames, res.observations.size(), per_profile, f_number, line_width, wavelength,
             peak, threads, repeats);
  fmt::print("{:<24} {:>14} {:>14} {:>10}\n", "model", "wall ms/frame", "CPU ms/frame", "CPU / 1D");
  const double cpu_1d = bench::median(models[1].cpu);
  for (const Model& m : models)
    fmt::print("{:<24} {:>14.3f} {:>14.3f} {:>10.2f}\n", m.name, 1e3 * bench::median(m.wall) / frames,
               1e3 * bench::median(m.cpu) / frames, bench::median(m.cpu) / cpu_1d);

  // The height errors.
  sim::NoiseSpec none;
  const auto ideal = p.simulator->measure(res, p.cameras, p.laser, p.trajectory, none, 1);
  // The physics model's speckle sigma_z (Dorsch) at the same points: C = 1, the detector's part
  // negligible (SNR 1e12).
  sim::NoiseSpec physics;
  physics.model = sim::NoiseModelKind::physics;
  physics.physics.wavelength_used_nm = wavelength;
  physics.physics.line_width_used_mm = line_width;
  physics.physics.peak = peak;
  for (const auto& c : scene.cameras) physics.physics.cameras.push_back({c.f_mm, f_number, 1e12});
  sim::ScanResult withsigma = res;
  p.simulator->stripe_sigma(withsigma, p.cameras, p.laser, p.trajectory, physics);
  std::vector<double> dorsch(withsigma.sigma_z_mm.begin(), withsigma.sigma_z_mm.end());
  fmt::print("Dorsch sigma_z (physics model, C = 1): median {:.4f} mm\n", bench::median(dorsch));
  fmt::print("{:<24} {:>11} {:>13} {:>13} {:>15} {:>17} {:>15}\n", "model", "sd dz (mm)", "speckle (mm)",
             "robust sd", "robust speckle", "profile mean sd", "if independent");
  double sd_off = 0, robust_off = 0;
  for (const Model& m : models) {
    std::vector<sim::MeasuredPoint> cloud(res.observations.size());
    sim::measure_range_detected(*p.simulator, res, p.cameras, p.laser, p.trajectory, none, 1, m.v, 0, cloud.size(),
                                cloud.data());
    std::vector<double> dz(cloud.size());
    std::map<int, std::pair<double, double>> per_frame;  // sum, count
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      dz[i] = std::isfinite(m.v[i]) ? cloud[i].part_mm.z() - ideal[i].part_mm.z() : NAN;
      if (!std::isfinite(dz[i])) continue;
      auto& f = per_frame[res.observations[i].frame];
      f.first += dz[i], f.second += 1;
    }
    std::vector<double> means;
    for (const auto& [f, s] : per_frame)
      if (s.second > 10) means.push_back(s.first / s.second);
    const Spread sp = spread(dz), pm = spread(means);
    if (&m == &models[0]) sd_off = sp.sd, robust_off = sp.robust;
    const double speckle = std::sqrt(std::max(0.0, sp.sd * sp.sd - sd_off * sd_off));
    const double speckle_r = std::sqrt(std::max(0.0, sp.robust * sp.robust - robust_off * robust_off));
    fmt::print("{:<24} {:>11.5f} {:>13.5f} {:>13.5f} {:>15.5f} {:>17.6f} {:>15.6f}\n", m.name, sp.sd, speckle,
               sp.robust, speckle_r, pm.sd, sp.sd / std::sqrt(per_profile));
  }
  return 0;
}
