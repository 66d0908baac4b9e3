// lts-sim: the occlusion-aware scan simulation of one scene (paper sections 3-4.6).
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <optional>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "lts/catalog/catalog.hpp"
#include "lts/sim/output.hpp"
#include "lts/sim/requirements.hpp"
#include "lts/sim/scene.hpp"
#include "lts/sim/simulator.hpp"
#include "lts/sim/stripe_image.hpp"
#include "lts/uncertainty/uncertainty.hpp"
#include "cli.hpp"
#include "report.hpp"
#include "output_run.hpp"

namespace {

using namespace lts;
using clock_type = std::chrono::steady_clock;

double since(clock_type::time_point t0) { return std::chrono::duration<double>(clock_type::now() - t0).count(); }

struct Exit {
  int code;
};

// The frame rate each camera must reach, against what it reaches with its ROI (catalogue cameras).
void check_frame_rates(const sim::Scene& scene) {
  double rate = scene.motion.frame_rate_hz;
  if (scene.motion.trigger_mm > 0 && !scene.motion.passes.empty())
    rate = scene.motion.passes.front().speed / scene.motion.trigger_mm;
  for (const auto& r : scene.motion.regions)
    rate = std::max(rate, r.frame_rate_hz > 0 ? r.frame_rate_hz
                                              : scene.motion.passes.front().speed / r.trigger);
  for (const auto& c : scene.cameras) {
    if (!c.device) continue;
    const int rows = c.roi_rows[1] > 0 ? c.roi_rows[1] : c.vres;
    const double max_fps = c.device->max_frame_rate_hz(rows);
    if (rate > max_fps * (1 + 1e-9))
      throw sim::InputError(fmt::format(
          "{}: camera '{}' ({}) reaches {:.1f} Hz with {} ROI rows, the scan needs {:.1f} Hz: lower "
          "[motion] frame_rate_hz, reduce roi_rows, or lower speed_mm_s",
          scene.file.string(), c.name, c.camera_id, max_fps, rows, rate));
  }
}

void print_summary(const sim::Metrics& m, const sim::Scene& scene) {
  auto row = [](const char* name, const std::string& value) { fmt::print("  {:<22} {}\n", name, value); };
  fmt::print("lts-sim: {}\n", scene.file.string());
  row("frames", fmt::format("{}", m.frames));
  row("points", fmt::format("{}", m.points));
  row("rays", fmt::format("{} ({} refined)", m.rays, m.refined_rays));
  row("coverage", fmt::format("{:.2f} % of {:.1f} mm2 (radius {:.4f} mm)", 100 * m.coverage_fraction,
                              m.target_area_mm2, m.coverage_radius_mm));
  for (const auto& [g, f] : m.coverage_by_group) row(("  " + g).c_str(), fmt::format("{:.2f} %", 100 * f));
  if (m.unreachable_area_mm2 > 0) row("unreachable", fmt::format("{:.1f} mm2 (not in the target)", m.unreachable_area_mm2));
  // The requirements' statistic (p95 unless [requirements] quantile says otherwise).
  const bool p95 = m.quantile == 0.95;
  const std::string stat = p95 ? "p95" : fmt::format("q{:g}", 100 * m.quantile);
  auto res = [&](const char* name, const sim::Quantiles& q) {
    const std::string label = fmt::format("{} median / {}", name, stat);
    row((label.size() > 22 ? fmt::format("{} median/{}", name, stat) : label).c_str(),
        fmt::format("{:.5f} / {:.5f} mm", q.median, p95 ? q.p95 : q.at_q));
  };
  res("ps_x", m.ps_x_mm);
  res("ps_y", m.ps_y_mm);
  res("ps_z", m.ps_z_mm);
  res("ps_surface", m.ps_surface_mm);
  row("cycle time", fmt::format("{:.3f} s", m.cycle_time_s));
  row("min clearance", std::isfinite(m.min_clearance_mm) ? fmt::format("{:.2f} mm", m.min_clearance_mm)
                                                          : std::string("no housing modelled"));
  row("collision", m.collision ? "YES" : "no");
  row("occluded laser/camera", fmt::format("{} / {}", m.occluded_laser, m.occluded_camera));
  row("outside view", fmt::format("{}", m.outside_view));
  if (m.aperture) row("out of focus", fmt::format("{}", m.out_of_focus));
  row("seconds", fmt::format("load {:.3f}, build {:.3f}, trace {:.3f}, total {:.3f}", m.seconds.load,
                             m.seconds.build, m.seconds.trace, m.seconds.total));
}

void print_uncertainty(const uncertainty::UncertaintyResult& u) {
  fmt::print("uncertainty (JCGM 101, {} trials{}, seed {}):\n", u.trials,
             u.adaptive ? fmt::format(", adaptive, {} stages, {}", u.stages, u.converged ? "stable" : "NOT stable") : "",
             u.seed);
  fmt::print("  {:<16} {:<9} {:>12} {:>10} {:>25} {:>10} {:>7}  {}\n", "feature", "quantity", "estimate mm", "u mm",
             "95 % interval mm", "U mm", "U/T", "decision");
  for (const auto& f : u.features) {
    if (!f.ok) {
      fmt::print("  {:<16} {:<9} {}\n", f.name, f.quantity, f.reason);
      continue;
    }
    fmt::print("  {:<16} {:<9} {:>12.6f} {:>10.6f} {:>25} {:>10.6f} {:>7.3f}  {}\n", f.name, f.quantity,
               f.stats.estimate_mm, f.stats.u_mm,
               fmt::format("[{:.6f}, {:.6f}]", f.stats.interval95_mm[0], f.stats.interval95_mm[1]), f.U_mm, f.u_over_t,
               f.decision);
  }
}

// Requirement checks of [requirements] (sim::check_requirements, DESIGN.md "Requirements: one
// meaning each"): returns false when any fails.
bool check_requirements(const sim::Metrics& m, const sim::Scene& scene, bool print, nlohmann::json& j) {
  const auto checks = sim::check_requirements(m, scene.requirements, scene.housing);
  bool ok = true;
  if (print && !checks.empty()) fmt::print("requirements:\n");
  for (const auto& c : checks) {
    ok = ok && c.pass;
    j[c.name] = {{"pass", c.pass}, {"detail", c.detail}};
    if (print) fmt::print("  {:<22} {} ({})\n", c.name, c.pass ? "pass" : "FAIL", c.detail);
  }
  return ok;
}

// metrics.json's "peak_detection" (lts-sim --peaks).
nlohmann::json peak_json(const sim::PeakErrorStats& s, const sim::LineDiagnostics& d, const std::string& detector,
                         double seconds) {
  return {{"detector", detector},       {"error_abs_median_px", s.median_abs_px}, {"error_abs_p95_px", s.p95_abs_px},
          {"error_mean_px", s.mean_px}, {"columns", s.detected},                 {"columns_without_peak", s.missed},
          {"columns_saturated", d.saturated}, {"line_sigma_median_px", d.sigma_median_px}, {"seconds", seconds}};
}

// --peaks: what makes the detected centres worse than the detector's noise, said on stderr: a line
// clipped at the full well (a plateau: its centre only to about half its width), and a line much
// narrower than a pixel (pixel locking: the sub-pixel detectors pull towards pixel centres;
// DESIGN.md "Stripe image and peak detectors").
void warn_about_lines(const sim::LineDiagnostics& d) {
  if (d.columns == 0) return;
  if (d.saturated > d.columns / 100)
    std::fprintf(stderr,
                 "lts-sim: warning: %zu of %zu rendered columns reach the sensor's full scale (the line's top is "
                 "clipped): shorten [stripe] exposure_us or lower power_mw\n",
                 d.saturated, d.columns);
  if (d.sigma_median_px < 0.5)
    std::fprintf(stderr,
                 "lts-sim: warning: the line is %.2f px (sigma, median) on the sensor, mostly in one pixel: the "
                 "sub-pixel detectors lock towards pixel centres; a wider line or a defocus spreads it\n",
                 d.sigma_median_px);
}

// The command line, as given.
struct Options {
  std::string scene_path, out_dir, catalog_dir, report_path;
  bool json = false, quiet = false;
  int threads = 0, stride = 1, samples = 0;
  std::string mc;
  int mc_digits = 0;
  long long mc_batch = 0;
  std::string max_memory;
  bool list_groups = false;
  std::string peaks;
  std::vector<std::string> peak_names;
};

void define_options(CLI::App& app, Options& o) {
  app.add_option("scene", o.scene_path, "scene file (TOML; keys in README.md)")->required();
  app.add_option("--out", o.out_dir, "folder for points.ply, sensor.json, metrics.json, coverage.ply, images, manifest.json "
                                     "(replaced as a whole set; other files in it are kept)");
  apps::add_max_memory_option(app, o.max_memory);
  app.add_flag("--json", o.json, "print metrics.json on stdout instead of the summary");
  app.add_option("--report", o.report_path, "one self-contained HTML file: the scene's requirements and metrics, the "
                                            "station to scale, the coverage and ps_z maps, a 3D view");
  apps::add_catalog_and_threads_options(app, o.catalog_dir, o.threads);
  app.add_option("--frame-stride", o.stride, "simulate every n-th frame (fidelity trade)")->check(CLI::Range(1, 1000000));
  app.add_option("--samples", o.samples, "laser samples per frame (override the scene)")->check(CLI::Range(0, 1 << 20));
  apps::add_quiet_flag(app, o.quiet);
  app.add_flag("--list-groups", o.list_groups,
               "print the part's groups (triangles, area, bounding box in the part frame, mm) and exit");
  app.add_option("--mc", o.mc,
                 "Monte Carlo uncertainty of the scene's [[feature]]s: N trials, or 'auto' (JCGM 101 7.9 "
                 "adaptive procedure)");
  app.add_option("--mc-digits", o.mc_digits, "--mc auto: significant digits of u the 95 % interval must be stable to "
                                             "(JCGM 101 7.9.2; default 1)")->check(CLI::Range(1, 4));
  app.add_option("--mc-batch", o.mc_batch, "--mc auto: trials per stage (default max(J, 10^4), JCGM 101 7.9.4)")
      ->check(CLI::Range(10LL, 10'000'000LL));
  // --peaks (DESIGN.md "Stripe image and peak detectors"): render each column's stripe, detect the
  // line on it and triangulate the detected v.
  for (const auto& d : calc::kPeakDetectors) o.peak_names.emplace_back(d.name);
  app.add_option("--peaks", o.peaks, "render the radiometric stripe image per column and triangulate the line "
                                     "centre a sub-pixel peak detector finds on it: cog, gauss or zero")
      ->check(CLI::IsMember(o.peak_names));
}

// A report that cannot be written is refused before the scan: not a folder, and its nearest
// existing ancestor a folder this process may write in.
void check_report_writable(const std::string& report_path) {
  if (!report_path.empty()) {
    std::error_code ec;
    const std::filesystem::path rp = std::filesystem::absolute(report_path, ec);
    if (std::filesystem::is_directory(rp, ec))
      throw sim::InputError(fmt::format("--report: {} is a folder", report_path));
    std::filesystem::path up = rp.parent_path();
    while (!up.empty() && !std::filesystem::exists(up, ec) && up != up.parent_path()) up = up.parent_path();
    if (!std::filesystem::is_directory(up, ec))
      throw sim::InputError(fmt::format("--report: {}: {} is not a folder", report_path, up.string()));
    if (::access(up.c_str(), W_OK | X_OK) != 0)
      throw sim::InputError(fmt::format("--report: {}: cannot write in {}", report_path, up.string()));
  }
}

// --list-groups: the part's groups in the outputs' part frame.
void print_groups(const sim::Scene& scene) {
  sim::PartUnits units = scene.part_units;
  if (units.deflection_mm == 0 && scene.requirements.pz_mm > 0) units.deflection_mm = scene.requirements.pz_mm / 4;
  units.deflection_mm /= scene.part.scale.cwiseAbs().maxCoeff();  // in the scaled part, as prepare_scene
  sim::Mesh part = sim::load_part(scene.part_mesh, units);
  for (auto& v : part.vertices_mm) v = scene.part.scale.cwiseProduct(v);  // the outputs' part frame
  std::fputs(sim::list_groups(part).c_str(), stdout);
}

// The part's repairs, its placed size, and a warning when the size suggests another unit
// (DESIGN.md "CAD import and units").
void print_part(const sim::Scene& scene, const sim::PreparedScene& prepared, bool json) {
  for (const auto& line : prepared.simulator->part_cad().repairs.messages(prepared.simulator->part_cad().name))
    std::fprintf(stderr, "lts-sim: %s\n", line.c_str());
  {
    const sim::PartReport& pr = prepared.part_report;
    const Eigen::Vector3d placed = prepared.simulator->table_bounds().sizes();
    std::fprintf(json ? stderr : stdout, "part: %s: units %s (%s), %s up; placed size %.4g x %.4g x %.4g mm\n",
                 scene.part_mesh.string().c_str(), pr.units.c_str(), pr.units_source.c_str(), pr.up.c_str(),
                 placed.x(), placed.y(), placed.z());
    const std::string w = sim::size_warning(placed, pr.units);
    if (!w.empty()) std::fprintf(stderr, "lts-sim: warning: %s: %s\n", scene.part_mesh.string().c_str(), w.c_str());
  }
}

// One scene's run: the scan, the measured cloud where it is needed whole, the detected lines
// (--peaks) and the uncertainty (--mc).
struct SceneRun {
  SceneRun(const sim::Scene& scene_, const sim::PreparedScene& prepared_) : scene(scene_), prepared(prepared_) {}
  const sim::Scene& scene;
  const sim::PreparedScene& prepared;
  bool images = false;  // frame images asked ([output] images with --out)
  sim::ScanResult result;
  std::vector<sim::MeasuredPoint> measured;
  std::vector<double> v_detected, peak_error_px;
  std::optional<sim::PeakErrorStats> peak_stats;
  sim::LineDiagnostics line_diagnostics;  // --peaks: saturated columns, the line's width
  double peaks_s = 0;
  std::optional<uncertainty::UncertaintyResult> uncertainty_result;
};

// The scan (memory checked first) and the physics noise model's per-point sigma.
void scan(const Options& o, std::size_t memory_budget, SceneRun& s) {
  const sim::PreparedScene& p = s.prepared;
  sim::ScanOptions options;
  options.frame_stride = o.stride;
  options.samples_override = o.samples;
  options.quantile = s.scene.requirements.quantile;
  // The physics noise model: each point's sigma from its geometry, where the tracer makes the
  // point (DESIGN.md "Stripe noise from physics"); nothing for any other model.
  options.physics_noise = &s.scene.noise;
  const bool bar = !o.quiet && !o.json && isatty(STDERR_FILENO);
  if (bar)
    options.progress = [](double f) {
      const int w = 40, n = static_cast<int>(f * w);
      std::fprintf(stderr, "\rtracing [%s%s] %3d%%", std::string(n, '#').c_str(), std::string(w - n, ' ').c_str(),
                   static_cast<int>(100 * f));
    };
  apps::check_scan_memory(sim::estimate_scan_memory(*p.simulator, p.cameras, p.trajectory, options, s.images,
                                                    s.images ? s.scene.image_frames.size() : 0),
                          memory_budget, s.scene.file.string(), s.images);
  s.result = p.simulator->scan(p.cameras, p.laser, p.trajectory, s.scene.housing, options);
  if (bar) std::fprintf(stderr, "\n");
}

// Points first to last of the measured cloud into dst (noise of eqs. 7 and 11), at --peaks'
// detected line centres where there are any.
void measure_block(const SceneRun& s, std::size_t first, std::size_t last, sim::MeasuredPoint* dst) {
  const sim::PreparedScene& p = s.prepared;
  const sim::NoiseSpec& noise = s.scene.noise;
  if (!s.v_detected.empty())
    sim::measure_range_detected(*p.simulator, s.result, p.cameras, p.laser, p.trajectory, noise, noise.seed,
                                s.v_detected, first, last, dst);
  else
    p.simulator->measure_range(s.result, p.cameras, p.laser, p.trajectory, noise, noise.seed, first, last, dst);
}

// The measured cloud (noise of eqs. 7 and 11) as a whole when frame images need it (else it is
// made block by block while points.ply is written), and --peaks' detected line centres.
void measure(const Options& o, const catalog::Catalog& catalog, SceneRun& s) {
  const sim::PreparedScene& p = s.prepared;
  if (s.images)
    s.measured = p.simulator->measure(s.result, p.cameras, p.laser, p.trajectory, s.scene.noise, s.scene.noise.seed);
  // --peaks: the detected line centres (rendered and detected per column), measured in their place.
  if (!o.peaks.empty()) {
    const auto tp = clock_type::now();
    const sim::StripeSpec stripe = sim::stripe_spec(s.scene, catalog);
    s.v_detected = sim::detect_lines(s.result, p.cameras, p.laser, p.trajectory, *p.simulator, stripe,
                                     *calc::peak_detector_from_name(o.peaks), s.scene.noise.seed, &s.line_diagnostics);
    warn_about_lines(s.line_diagnostics);
    s.peak_error_px = sim::peak_errors_px(s.result, s.v_detected);
    s.peak_stats = sim::peak_error_stats(s.peak_error_px);
    s.peaks_s = since(tp);
    if (s.images) measure_block(s, 0, s.measured.size(), s.measured.data());  // the frame images show the detected line
  }
}

// --mc: the trials, N from 2 to 10^7 or the adaptive procedure (JCGM 101 7.9), and the options
// the scan used.
uncertainty::McOptions mc_options(const Options& o, const sim::Scene& scene) {
  uncertainty::McOptions mo;
  if (o.mc == "auto") {
    mo.adaptive = true;
  } else {
    std::size_t used = 0;
    long long n = 0;
    try {
      n = std::stoll(o.mc, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != o.mc.size() || n < 2 || n > 10'000'000)
      throw sim::InputError(fmt::format("--mc: '{}' is not a trial count from 2 to 10000000 or 'auto'", o.mc));
    mo.trials = static_cast<std::size_t>(n);
  }
  if (o.mc_digits > 0) mo.ndig = o.mc_digits;
  if (o.mc_batch > 0) mo.batch_trials = static_cast<std::size_t>(o.mc_batch);
  mo.seed = scene.noise.seed;
  mo.threads = o.threads;
  mo.frame_stride = o.stride;
  mo.samples_override = o.samples;
  return mo;
}

// Monte Carlo uncertainty (GUM Supplement 1): trials reuse the ideal hits unless the scene asks
// for instance variation.
void run_mc(const Options& o, SceneRun& s) {
  if (o.mc.empty()) return;
  if (s.scene.features.empty())
    throw sim::InputError(fmt::format("{}: --mc needs at least one [[feature]] in the scene", s.scene.file.string()));
  const uncertainty::McOptions mo = mc_options(o, s.scene);
  const sim::PreparedScene& p = s.prepared;
  s.uncertainty_result =
      uncertainty::run_uncertainty(*p.simulator, s.result, p.cameras, p.laser, p.trajectory, s.scene, mo);
}

// metrics.json: the metrics, the requirement checks and (peaks) --peaks' detection.
nlohmann::json metrics_document(const Options& o, const SceneRun& s, bool peaks) {
  nlohmann::json mj = sim::metrics_json(s.result.metrics);
  if (peaks && s.peak_stats) mj["peak_detection"] = peak_json(*s.peak_stats, s.line_diagnostics, o.peaks, s.peaks_s);
  nlohmann::json req = nlohmann::json::object();
  mj["requirements_met"] = check_requirements(s.result.metrics, s.scene, false, req);
  mj["requirements"] = req;
  return mj;
}

// --out: the whole output set, published at once (sim::OutputSet).
void write_outputs(const Options& o, const catalog::Catalog& catalog, const std::filesystem::path& out_path,
                   clock_type::time_point t0, SceneRun& s) {
  if (out_path.empty()) return;
  const sim::PreparedScene& p = s.prepared;
  const sim::Scene& scene = s.scene;
  const sim::MeasureRange block = [&s](std::size_t first, std::size_t last, sim::MeasuredPoint* dst) {
    measure_block(s, first, last, dst);
  };
  sim::OutputSet out(out_path, "lts-sim");
  out.add("points.ply", [&](std::ostream& os) {
    sim::write_points_ply(os, s.result, block, p.cameras, s.peak_stats ? &s.peak_error_px : nullptr);
  }, true);
  out.add("sensor.json", [&](std::ostream& os) { os << sim::sensor_json(p.cameras, p.laser).dump(2) << "\n"; });
  out.add("coverage.ply", [&](std::ostream& os) { sim::write_coverage_ply(os, *p.simulator, s.result); }, true);
  // The frames drawn from the stripe image's radiometric rendering (lts/sim/stripe_image.hpp).
  const sim::StripeSpec frame_stripe = scene.image_frames.empty() ? sim::StripeSpec{} : sim::stripe_spec(scene, catalog);
  for (int f : scene.image_frames) {
    if (f >= static_cast<int>(p.trajectory.frames.size()))
      throw sim::InputError(fmt::format("{}: [output] images: frame {} is past the last frame ({})",
                                        scene.file.string(), f, p.trajectory.frames.size() - 1));
    for (std::size_t c = 0; c < p.cameras.size(); ++c)
      out.add(fmt::format("frame{:05d}_cam{}.png", f, c), [&, f, c](std::ostream& os) {
        sim::write_frame_png(os, sim::render_frame(s.result, p.cameras, p.laser, p.trajectory, *p.simulator,
                                                   frame_stripe, scene.noise.seed, f, static_cast<int>(c)));
      }, true);
  }
  if (s.uncertainty_result)
    for (const auto& file : uncertainty::uncertainty_files(*s.uncertainty_result))
      out.add(file.first, [&file](std::ostream& os) { os << file.second; }, true);
  s.result.metrics.seconds.total = since(t0);
  const nlohmann::json mj = metrics_document(o, s, true);
  out.add("metrics.json", [&](std::ostream& os) { os << mj.dump(2) << "\n"; });
  const apps::CommitGuard guard;  // interruption cleanup (output_run.hpp)
  out.commit();
}

// --report: the one HTML file.
void write_report(const Options& o, const SceneRun& s) {
  if (o.report_path.empty()) return;
  const sim::Scene& scene = s.scene;
  const std::optional<uncertainty::UncertaintyResult>& u = s.uncertainty_result;
  apps::report::Input in;
  in.program = "lts-sim";
  in.title = scene.file.string();
  in.metrics = metrics_document(o, s, false);
  in.request = {{"scene", scene.file.string()}, {"part", scene.part_mesh.string()},
                {"requirements", in.metrics["requirements"]}};
  in.extra = {{"scene.toml", sim::scene_to_toml(scene)}};
  if (u)
    for (const auto& file : uncertainty::uncertainty_files(*u))
      if (file.first == "uncertainty.json") in.uncertainty = nlohmann::json::parse(file.second, nullptr, false);
  apps::report::Run run;
  run.simulator = s.prepared.simulator.get();
  run.cameras = &s.prepared.cameras;
  run.laser = &s.prepared.laser;
  run.trajectory = &s.prepared.trajectory;
  run.result = &s.result;
  run.housing = scene.housing;
  run.coverage_target = scene.coverage.target;
  run.laser_sigma_px = scene.noise.laser_sigma_px;
  if (u && !u->samples.empty()) {
    run.sample_std_mm.emplace();
    for (const auto& smp : u->samples) run.sample_std_mm->push_back(smp.std_mm);
    run.sample_std_trials = std::min(uncertainty::McOptions{}.sample_std_trials, u->trials);  // mo keeps the default
  }
  in.run = run;
  apps::report::write(o.report_path, in);
}

// stdout: metrics.json (--json) or the summary, the requirement checks and the uncertainty table.
void print_results(const Options& o, const SceneRun& s) {
  if (o.json) {
    std::cout << metrics_document(o, s, true).dump(2) << "\n";
    return;
  }
  print_summary(s.result.metrics, s.scene);
  if (const auto& ps = s.peak_stats)
    fmt::print("  {:<22} {:.4f} / {:.4f} px (mean {:+.4f} px; {} columns, {} without a peak, {} saturated; "
               "line sigma {:.2f} px; {:.3f} s)\n",
               fmt::format("peaks {} |err| med/p95", o.peaks), ps->median_abs_px, ps->p95_abs_px, ps->mean_px,
               ps->detected, ps->missed, s.line_diagnostics.saturated, s.line_diagnostics.sigma_median_px, s.peaks_s);
  nlohmann::json req = nlohmann::json::object();
  check_requirements(s.result.metrics, s.scene, true, req);
  if (s.uncertainty_result) print_uncertainty(*s.uncertainty_result);
}

// The stages in order: options, output lock and budget, scene, scan, measurement, uncertainty,
// outputs, report, stdout.
int run(int argc, char** argv) {
  CLI::App app{"lts-sim: occlusion-aware laser triangulation scan simulation of a scene (TOML)"};
  Options o;
  define_options(app, o);
  if (const std::optional<int> done = apps::parse_command_line(app, argc, argv, "lts-sim")) return *done;

  // Output set, lock and memory budget (output_run.hpp): checked before any work.
  // The Monte Carlo trials draw each point from the noise model ([noise], eq. 7 or the physics
  // sigma), not from rendered stripes: refused rather than one of the two options ignored.
  if (!o.peaks.empty() && !o.mc.empty())
    throw sim::InputError("--peaks and --mc together are not supported: the Monte Carlo trials draw from the "
                          "scene's [noise] model, not from rendered stripes (for a sigma from the line, the aperture "
                          "and the SNR under --mc: [noise] model = \"physics\", README.md)");
  std::optional<sim::OutputLock> out_lock;
  std::filesystem::path out_path;
  if (app.count("--out")) {
    out_path = sim::output_folder(o.out_dir);
    out_lock.emplace(out_path, "lts-sim");
  }
  const std::size_t memory_budget = o.max_memory.empty() ? 0 : sim::parse_memory_size(o.max_memory);  // 0: none
  check_report_writable(o.report_path);
  apps::install_interrupt_cleanup("lts-sim");
  const auto t0 = clock_type::now();
  const catalog::Catalog catalog =
      o.catalog_dir.empty() ? catalog::Catalog::builtin() : catalog::Catalog::load_dir(o.catalog_dir);
  sim::Scene scene = sim::read_scene(o.scene_path, catalog);
  // --max-memory bounds the CAD mesher too (as in lts-design): a STEP/IGES part or fixture meshed
  // too finely is stopped, naming its deflection, before it takes the machine's memory.
  scene.part_units.max_memory_bytes = memory_budget;
  for (auto& f : scene.fixtures) f.units.max_memory_bytes = memory_budget;
  uncertainty::check_features(scene);  // the [[feature]] kinds, against lts_uncertainty's table
  if (o.list_groups) {
    print_groups(scene);
    return 0;
  }
  check_frame_rates(scene);
  sim::PreparedScene prepared = sim::prepare_scene(scene, o.threads);
  print_part(scene, prepared, o.json);
  const double load_s = since(t0) - prepared.simulator->build_seconds();
  SceneRun s{scene, prepared};
  s.images = !out_path.empty() && !scene.image_frames.empty();
  scan(o, memory_budget, s);
  measure(o, catalog, s);
  run_mc(o, s);

  s.result.metrics.seconds.load = load_s;
  s.result.metrics.seconds.build = prepared.simulator->build_seconds();
  write_outputs(o, catalog, out_path, t0, s);
  s.result.metrics.seconds.total = since(t0);
  write_report(o, s);
  print_results(o, s);
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return lts::apps::guarded_main(argc, argv, "lts-sim", run, ""); }
