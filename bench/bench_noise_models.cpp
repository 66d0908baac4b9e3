// bench_noise_models: the fidelity-speed trade across the noise models (DESIGN.md "Noise model",
// "Stripe noise from physics"), side by side in one run on one scene (default: the plate of
// examples/plate_flatness.toml):
//   none      the ideal sensor: the scan and the measured cloud without noise;
//   analytic  paper eq. (7), one sigma_l (px) for every point (the scene's laser_sigma_px, or
//             --sigma-px), plus the same measured cloud;
//   physics   each point's sigma from speckle and the peak detector, computed by the scan where
//             it makes each point (ScanOptions::physics_noise), then the measured cloud drawn
//             from it; and its peak-detector part alone (speckle contrast C = 0), what the
//             rendered stripe (no speckle in it) should come near; and the scan with the sigma
//             but no measured cloud, against the plain scan (the sigma's own cost);
//   rendered  each column's stripe rendered radiometrically and the line found on it by the same
//             peak detector (sim::detect_lines, lts-sim --peaks), the detected v triangulated
//             (sim::measure_range_detected). Its line's peak is set to the physics model's well fill
//             (0.5 full well, calc::WellFillBudget) so both see the same signal; the lens at the
//             physics model's F-number, the same line width.
// Per model: wall time per frame (median of --repeats rounds, the models alternating in each round),
// the ratio to the plain scan, and the height error it leaves in the cloud (rms of measured minus
// ideal Z over the points, and its median |dz|), with the physics model's median and p95 sigma_z;
// process CPU seconds beside the wall time (on a loaded machine the CPU varies far less); the
// sigma's cost also as the difference of each scan's fastest round (a busy machine only adds to
// a round, so the minimum is the steadiest figure under load). Then
// the separate pass Simulator::stripe_sigma alone against the plain per-point oracle of the tests
// (tests/sim/stripe_sigma_reference.hpp, the code before 2026-12-22), alternating, and the points
// whose sigma differs between the scan's, the pass's and the oracle's (and by more than 1e-6 relative).
//
//   build/bin/bench_noise_models [--scene examples/plate_flatness.toml] [--threads 2] [--repeats 5]
//        [--sigma-px 0.03] [--wavelength-nm 660] [--line-width-mm 0.1] [--f-number N] [--snr S]
//        [--peak cog|gauss|zero] [--no-rendered] [--sigma-only]
// --sigma-only: the plain scan and the scan with the physics sigma alone (the goal metric), then
// the separate pass and the oracle. First, per camera, the build of its calc::PeakSigmaCurve (white
// at its snr, and at its light budget's shot and read noise, first and cached). Without --snr the
// physics model's peak detector sees the light budget's shot and read noise; --snr S makes it white.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <tbb/global_control.h>

#include "bench_util.hpp"
#include "lts/calc/stripe_noise.hpp"
#include "lts/catalog/catalog.hpp"
#include "lts/sim/scene.hpp"
#include "lts/sim/simulator.hpp"
#include "lts/sim/stripe_image.hpp"
#include "stripe_sigma_reference.hpp"  // tests/sim: the plain per-point oracle

namespace {
using namespace lts;
using clk = std::chrono::steady_clock;
double since(clk::time_point t) { return std::chrono::duration<double>(clk::now() - t).count(); }
}  // namespace

int main(int argc, char** argv) {
  std::string scene_path = std::string(LTS_SOURCE_DIR) + "/examples/plate_flatness.toml";
  int threads = 2, repeats = 5;
  double sigma_px = -1, wavelength = 660, line_width = 0.1, f_number = 0, snr = 0;
  std::string peak = "cog";
  bool rendered = true, sigma_only = false;
  CLI::App app{"bench_noise_models: the noise models' fidelity-speed trade side by side"};
  bench::add_run_options(app, scene_path, threads, &repeats);
  app.add_option("--sigma-px", sigma_px, "the analytic model's sigma_l, px (default: the scene's laser_sigma_px)");
  bench::add_line_options(app, wavelength, line_width, peak);
  app.add_option("--f-number", f_number, "every lens' F-number (default: each lens' working F-number, else 8)");
  app.add_option("--snr", snr, "the line peak's SNR (default: the light budget, half the full well)");
  bool no_rendered = false;
  app.add_flag("--no-rendered", no_rendered, "leave out the rendered stripe");
  app.add_flag("--sigma-only", sigma_only, "the plain scan and the scan with the physics sigma alone, then the pass and the oracle");
  if (auto status = lts::apps::parse_command_line(app, argc, argv, "bench_noise_models")) return *status;
  rendered = !no_rendered && !sigma_only;
  const auto detector = calc::peak_detector_from_name(peak);
  if (!detector) {
    std::fprintf(stderr, "bench_noise_models: --peak %s is not cog, gauss or zero\n", peak.c_str());
    return 2;
  }
  tbb::global_control control(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
  const sim::Scene scene = sim::read_scene(scene_path, catalog::Catalog::builtin());
  const sim::PreparedScene p = sim::prepare_scene(scene, threads);
  sim::ScanOptions so;
  so.coverage = false;
  so.clearance = false;

  sim::NoiseSpec none;
  sim::NoiseSpec analytic;
  analytic.laser_sigma_px = sigma_px >= 0 ? sigma_px : scene.noise.laser_sigma_px;
  sim::NoiseSpec physics;
  physics.model = sim::NoiseModelKind::physics;
  physics.physics.wavelength_used_nm = wavelength;
  physics.physics.line_width_used_mm = line_width;
  physics.physics.peak = peak;
  // The rendered stripe with the physics model's inputs: the same line, aperture and well fill.
  sim::StripeSpec stripe = sim::stripe_spec(scene, catalog::Catalog::builtin());
  stripe.laser.line_width_mm = line_width;
  stripe.laser.width_vs_distance.clear();
  stripe.laser.wavelength_nm = wavelength;
  for (std::size_t k = 0; k < scene.cameras.size(); ++k) {
    const sim::CameraSpec& c = scene.cameras[k];
    calc::WellFillBudget b;
    if (c.device && c.device->full_well_e) b.full_well_e = *c.device->full_well_e;
    if (c.device && c.device->read_noise_e) b.read_noise_e = *c.device->read_noise_e;
    const double n = f_number > 0 ? f_number : c.lens ? c.lens->working_f_number() : 8.0;
    const calc::PeakNoise pn = snr > 0 ? calc::PeakNoise{snr, 0.0} : calc::peak_noise_from_light_budget(b);
    physics.physics.cameras.push_back({c.f_mm, n, pn.snr, pn.shot_fraction});
    stripe.cameras[k].f_number = n;
    stripe.cameras[k].full_well_e = b.full_well_e;
    stripe.cameras[k].read_noise_e = b.read_noise_e;
  }
  // One peak for every camera (StripeSpec has one): the first camera's well fill.
  if (!scene.cameras.empty()) stripe.peak_electrons = 0.5 * stripe.cameras[0].full_well_e;

  struct Model {
    std::string name;
    const sim::NoiseSpec* noise;  // nullptr: the scan alone
    bool rendered = false;        // the rendered stripe and the peak detector (noise: none)
    bool cloud = true;            // with noise: also the measured cloud
    std::vector<double> seconds, cpu;  // wall and process CPU seconds per round
    double rms_dz_mm = 0, median_abs_dz_mm = 0;
    sim::Metrics metrics;
  };
  std::vector<Model> models;
  models.push_back({"plain scan (no measured cloud)", nullptr, false, true, {}, {}, 0, 0, {}});
  models.push_back({"scan + physics sigma (no measured cloud)", &physics, false, false, {}, {}, 0, 0, {}});
  if (!sigma_only) models.push_back({"none: ideal cloud", &none, false, true, {}, {}, 0, 0, {}});
  if (!sigma_only) {
    models.push_back({fmt::format("analytic: sigma_l {:g} px", analytic.laser_sigma_px), &analytic, false, true, {}, {}, 0, 0, {}});
    models.push_back({"physics: speckle + peak detector", &physics, false, true, {}, {}, 0, 0, {}});
  }
  // The physics model's peak-detector part alone (C = 0): what the rendered stripe, which has no
  // speckle, should leave.
  sim::NoiseSpec physics_peak = physics;
  physics_peak.physics.speckle_contrast = 0;
  if (!sigma_only) models.push_back({"physics, peak detector alone (C = 0)", &physics_peak, false, true, {}, {}, 0, 0, {}});
  if (rendered)
    models.push_back({fmt::format("rendered stripe + {} peak detection", peak), &none, true, true, {}, {}, 0, 0, {}});
  // The peak detector's curve per camera (calc::PeakSigmaCurve, built by each scan's physics sigma),
  // CPU: the white curve at the camera's snr (the first time in the process with the detector's
  // static tables), then at the camera's noise the first time (its shot-noise tables made) and
  // again (those cached, as every later scan in the process finds them).
  for (const auto& pc : physics.physics.cameras) {
    const calc::PeakNoise pn{pc.snr, pc.shot_fraction};
    const double c0 = bench::process_cpu_seconds();
    { const calc::PeakSigmaCurve c(*detector, pc.snr); }
    const double c1 = bench::process_cpu_seconds();
    { const calc::PeakSigmaCurve c(*detector, pn); }
    const double c2 = bench::process_cpu_seconds();
    { const calc::PeakSigmaCurve c(*detector, pn); }
    const double c3 = bench::process_cpu_seconds();
    std::printf("PeakSigmaCurve %s, snr %.4g: white %.2f ms CPU; shot fraction %.4g: first %.2f ms, again %.2f ms\n",
                peak.c_str(), pn.snr, 1e3 * (c1 - c0), pn.shot_fraction, 1e3 * (c2 - c1), 1e3 * (c3 - c2));
  }
  std::vector<double> rendered_t;
  std::size_t frames = 0, points = 0;
  sim::ScanResult last;  // the physics model's last scan (its sigma the scan's)
  for (int r = 0; r < repeats; ++r) {
    for (Model& m : models) {
      const auto t0 = clk::now();
      const double c0 = bench::process_cpu_seconds();
      sim::ScanOptions o = so;
      if (m.noise && m.noise->model == sim::NoiseModelKind::physics) o.physics_noise = m.noise;  // the sigma while tracing
      sim::ScanResult res = p.simulator->scan(p.cameras, p.laser, p.trajectory, scene.housing, o);
      if (m.noise && m.cloud) {
        std::vector<sim::MeasuredPoint> cloud;
        if (m.rendered) {
          const auto ts = clk::now();
          const std::vector<double> v = sim::detect_lines(res, p.cameras, p.laser, p.trajectory, *p.simulator, stripe,
                                                          *detector, 1);
          cloud.resize(res.observations.size());
          sim::measure_range_detected(*p.simulator, res, p.cameras, p.laser, p.trajectory, *m.noise, 1, v, 0,
                                      cloud.size(), cloud.data());
          rendered_t.push_back(since(ts));
        } else {
          cloud = p.simulator->measure(res, p.cameras, p.laser, p.trajectory, *m.noise, 1);
        }
        m.seconds.push_back(since(t0));
        m.cpu.push_back(bench::process_cpu_seconds() - c0);
        if (r == 0) {
          // rms of measured minus ideal height (part frame Z; outside the timing)
          double s2 = 0;
          const auto ideal = p.simulator->measure(res, p.cameras, p.laser, p.trajectory, none, 1);
          std::vector<double> adz(cloud.size());
          for (std::size_t i = 0; i < cloud.size(); ++i) {
            const double dz = cloud[i].part_mm.z() - ideal[i].part_mm.z();
            s2 += dz * dz;
            adz[i] = std::abs(dz);
          }
          m.rms_dz_mm = cloud.empty() ? 0 : std::sqrt(s2 / double(cloud.size()));
          m.median_abs_dz_mm = adz.empty() ? 0 : bench::median(adz);
        }
      } else {
        m.seconds.push_back(since(t0));
        m.cpu.push_back(bench::process_cpu_seconds() - c0);
      }
      frames = res.metrics.frames;
      points = res.metrics.points;
      m.metrics = res.metrics;
      if (m.noise == &physics && (m.cloud || sigma_only) && r + 1 == repeats) last = std::move(res);
    }
  }
  // The per-point sigma alone on the last scan, its arrays already there (the compute alone): the
  // separate pass Simulator::stripe_sigma against the plain per-point oracle of the tests (every
  // closed form through calc at every point; the simulator's code before 2026-12-22),
  // alternating; and the scan's sigma, the pass's and the oracle's compared point by point.
  const std::vector<float> scan_sv = last.sigma_v_px, scan_sz = last.sigma_z_mm;
  const sim::Metrics scan_metrics = last.metrics;
  std::vector<double> new_t, new_cpu, ref_t, ref_cpu;
  test::ReferenceSigma ref;
  for (int r = 0; r < repeats; ++r) {
    auto ts = clk::now();
    double cs = bench::process_cpu_seconds();
    p.simulator->stripe_sigma(last, p.cameras, p.laser, p.trajectory, physics);
    new_t.push_back(since(ts));
    new_cpu.push_back(bench::process_cpu_seconds() - cs);
    ts = clk::now();
    cs = bench::process_cpu_seconds();
    ref = test::reference_stripe_sigma(*p.simulator, last, p.cameras, p.laser, p.trajectory, physics);
    ref_t.push_back(since(ts));
    ref_cpu.push_back(bench::process_cpu_seconds() - cs);
  }
  // Points whose sigma differs between a and b (either array), those by more than 1e-6 relative
  // (the tests' bound against the oracle, tests/sim/test_stripe_sigma.cpp kSigmaRel), and the
  // largest relative difference.
  struct Differ {
    std::size_t n = 0, beyond = 0;
    double max_rel = 0;
  };
  auto differ = [&](const std::vector<float>& av, const std::vector<float>& az, const std::vector<float>& bv,
                    const std::vector<float>& bz) {
    Differ d;
    if (av.size() != bv.size()) d.n = d.beyond = std::max(av.size(), bv.size());
    auto rel = [](float x, float y) { return x == y ? 0.0 : std::abs(double(x) / double(y) - 1); };
    for (std::size_t i = 0; i < std::min(av.size(), bv.size()); ++i)
      if (av[i] != bv[i] || az[i] != bz[i]) {
        const double e = std::max(rel(av[i], bv[i]), rel(az[i], bz[i]));
        ++d.n;
        d.beyond += !(e <= 1e-6);
        d.max_rel = std::max(d.max_rel, e);
      }
    return d;
  };
  const Differ differ_ref = differ(scan_sv, scan_sz, ref.sigma_v_px, ref.sigma_z_mm);
  const Differ differ_pass = differ(scan_sv, scan_sz, last.sigma_v_px, last.sigma_z_mm);
  const bool same_quantiles = scan_metrics.sigma_v_px.median == last.metrics.sigma_v_px.median &&
                              scan_metrics.sigma_v_px.p95 == last.metrics.sigma_v_px.p95 &&
                              scan_metrics.sigma_z_mm.median == last.metrics.sigma_z_mm.median &&
                              scan_metrics.sigma_z_mm.p95 == last.metrics.sigma_z_mm.p95;

  const double plain = bench::median(models[0].seconds), plain_cpu = bench::median(models[0].cpu);
  fmt::print("bench_noise_models: {} | {} frames, {} points | {} threads | median of {} rounds, models alternating\n",
             scene_path, frames, points, threads, repeats);
  fmt::print("{:<40} {:>10} {:>8} {:>12} {:>8} {:>10} {:>11} {:>12} {:>12}\n", "model", "ms/frame", "x plain",
             "CPU ms/frame", "x plain", "rms dz um", "med|dz| um", "sigma_z med", "sigma_z p95");
  for (const Model& m : models) {
    const double t = bench::median(m.seconds), c = bench::median(m.cpu);
    const bool ph = m.noise && m.noise->model == sim::NoiseModelKind::physics;
    const bool dz = m.noise && m.cloud;
    fmt::print("{:<40} {:>10.4f} {:>8.3f} {:>12.4f} {:>8.3f} {:>10} {:>11} {:>12} {:>12}\n", m.name,
               1e3 * t / double(frames), t / plain, 1e3 * c / double(frames), c / plain_cpu,
               dz ? fmt::format("{:.3f}", 1e3 * m.rms_dz_mm) : "-", dz ? fmt::format("{:.3f}", 1e3 * m.median_abs_dz_mm) : "-",
               ph ? fmt::format("{:.2f} um", 1e3 * m.metrics.sigma_z_mm.median) : "-",
               ph ? fmt::format("{:.2f} um", 1e3 * m.metrics.sigma_z_mm.p95) : "-");
  }
  const double t_sg = bench::median(models[1].seconds), c_sg = bench::median(models[1].cpu);
  fmt::print("scan + physics sigma - plain scan (the sigma's cost; goal at most 20 %): wall {:.4f} s = {:.1f} % of the "
             "plain scan ({:.4f} s), CPU {:.4f} s = {:.1f} % ({:.4f} s)\n",
             t_sg - plain, 100 * (t_sg - plain) / plain, plain, c_sg - plain_cpu, 100 * (c_sg - plain_cpu) / plain_cpu,
             plain_cpu);
  // The same per round (the two scans run one after the other in each round, so a change of the
  // machine's load between rounds cancels), its median.
  std::vector<double> dt, dc;
  for (int r = 0; r < repeats; ++r) {
    dt.push_back(models[1].seconds[r] - models[0].seconds[r]);
    dc.push_back(models[1].cpu[r] - models[0].cpu[r]);
  }
  fmt::print("  per round, median: wall {:.4f} s = {:.1f} %, CPU {:.4f} s = {:.1f} % of the plain scan\n",
             bench::median(dt), 100 * bench::median(dt) / plain, bench::median(dc), 100 * bench::median(dc) / plain_cpu);
  // The fastest round of each (a busy machine only ever adds to a round's time, so on a loaded
  // machine the minimum is the steadiest estimate of the work itself).
  const double min_plain = *std::min_element(models[0].cpu.begin(), models[0].cpu.end());
  const double min_sg = *std::min_element(models[1].cpu.begin(), models[1].cpu.end());
  fmt::print("  fastest round of each: CPU {:.4f} s with the sigma, {:.4f} s plain: {:.4f} s = {:.1f} % of the plain scan\n",
             min_sg, min_plain, min_sg - min_plain, 100 * (min_sg - min_plain) / min_plain);
  if (!sigma_only) {
    const double t_an = bench::median(models[3].seconds), t_ph = bench::median(models[4].seconds);
    const double c_an = bench::median(models[3].cpu), c_ph = bench::median(models[4].cpu);
    fmt::print("physics - analytic: wall {:.4f} s = {:.1f} % of the plain scan, CPU {:.4f} s = {:.1f} %\n", t_ph - t_an,
               100 * (t_ph - t_an) / plain, c_ph - c_an, 100 * (c_ph - c_an) / plain_cpu);
  }
  fmt::print("per-point sigma on the last scan, alternating: the separate pass Simulator::stripe_sigma wall {:.4f} s, CPU "
             "{:.4f} s ({:.3f} us CPU per point, {:.1f} % of the plain scan's CPU); the plain oracle wall {:.4f} s, CPU "
             "{:.4f} s ({:.3f} us); CPU ratio {:.3f}\n",
             bench::median(new_t), bench::median(new_cpu), 1e6 * bench::median(new_cpu) / double(points),
             100 * bench::median(new_cpu) / plain_cpu, bench::median(ref_t), bench::median(ref_cpu),
             1e6 * bench::median(ref_cpu) / double(points), bench::median(new_cpu) / bench::median(ref_cpu));
  fmt::print("  points whose sigma (the scan's) differs from the oracle's: {} of {}, by more than 1e-6 relative: {} (max "
             "relative {:.3g}); from the separate pass's: {} (max {:.3g}); quantiles {}\n",
             differ_ref.n, ref.sigma_z_mm.size(), differ_ref.beyond, differ_ref.max_rel, differ_pass.n,
             differ_pass.max_rel, same_quantiles ? "the same" : "DIFFER");
  if (rendered)
    fmt::print("rendered - none: wall {:.4f} s = {:.1f} % of the plain scan (detect_lines + measure_range_detected: "
               "{:.4f} s; the line's peak {:g} e-)\n",
               bench::median(models.back().seconds) - bench::median(models[2].seconds),
               100 * (bench::median(models.back().seconds) - bench::median(models[2].seconds)) / plain,
               bench::median(rendered_t), stripe.peak_electrons);
  return 0;
}
