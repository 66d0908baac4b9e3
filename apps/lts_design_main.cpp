// lts-design: which catalogue camera and lens, at what standoff, tilt, ROI and frame rate, measure
// a part with the asked height resolution fastest, verified by the occlusion-aware simulation.
// Exit status: 0 a ranked table, 2 bad input, 3 no pair feasible (one line names the binding
// constraint and the nearest miss).
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>

#include "lts/calc/sensor.hpp"
#include "lts/catalog/catalog.hpp"
#include "lts/optimize/design.hpp"
#include "lts/sim/mesh.hpp"
#include "lts/sim/output.hpp"
#include "lts/sim/requirements.hpp"
#include "lts/sim/scene.hpp"
#include "lts/sim/simulator.hpp"
#include "cli.hpp"
#include "report.hpp"
#include "output_run.hpp"

namespace fs = std::filesystem;
using namespace lts;

namespace {

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

std::string price_text(const std::optional<double>& p) { return p ? fmt::format("{:.0f}", *p) : "-"; }

// Writes text to path (creating its folder); throws naming the file on failure.
void write_file(const fs::path& path, const std::string& text) {
  if (path.has_parent_path()) fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary);
  out << text;
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
}

// The catalogue entries a design rests on that no datasheet check backs (DESIGN.md "Catalogue
// conventions": unverified = true), as "camera,lens,..."; empty when every one was checked.
std::string unverified_parts(const catalog::Catalog& devices, const optimize::Candidate& c) {
  std::string out;
  auto add = [&](bool unverified, const char* what) {
    if (unverified) out += (out.empty() ? "" : ",") + std::string(what);
  };
  add(c.pair.camera && c.pair.camera->unverified, "camera");
  add(c.pair.lens && c.pair.lens->unverified, "lens");
  if (!c.design.laser_id.empty()) add(devices.laser(c.design.laser_id).unverified, "laser");
  if (!c.design.axis_id.empty()) add(devices.axis(c.design.axis_id).unverified, "axis");
  return out;
}

// Checks, before the search, that `path` can be written as a file (dir = false) or a folder
// (dir = true): it is of that kind where it exists, and it or its nearest existing ancestor is a
// writable folder. Touches nothing. Throws RequestError naming the option.
void check_writable(const char* option, const fs::path& path, bool dir) {
  if (path.empty()) return;
  std::error_code ec;
  const fs::path abs = fs::absolute(path, ec);
  const fs::file_status st = fs::status(abs, ec);
  if (fs::exists(st)) {
    if (dir && !fs::is_directory(st))
      throw optimize::RequestError(fmt::format("{}: {} exists and is not a folder", option, path.string()));
    if (!dir && fs::is_directory(st))
      throw optimize::RequestError(fmt::format("{}: {} is a folder", option, path.string()));
    if (::access(abs.c_str(), W_OK) != 0)
      throw optimize::RequestError(fmt::format("{}: {}: {}", option, path.string(), std::strerror(errno)));
    if (dir) return;
  }
  fs::path up = abs.parent_path();
  while (!up.empty() && !fs::exists(up, ec) && up != up.parent_path()) up = up.parent_path();
  if (!fs::is_directory(up, ec))
    throw optimize::RequestError(fmt::format("{}: {}: {} is not a folder", option, path.string(), up.string()));
  if (::access(up.c_str(), W_OK | X_OK) != 0)
    throw optimize::RequestError(fmt::format("{}: {}: cannot write in {}: {}", option, path.string(), up.string(),
                                             std::strerror(errno)));
}

// SIGINT and SIGTERM: one line on stderr, then the signal's default action (the exit status
// tells the shell which signal ended the program). Only async-signal-safe calls.
extern "C" void on_interrupt(int sig) {
  const char* msg = sig == SIGINT ? "lts-design: interrupted (SIGINT)\n"
                                  : "lts-design: terminated (SIGTERM)\n";
  const ssize_t n = ::write(STDERR_FILENO, msg, std::strlen(msg));
  (void)n;
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

// Which bound sets a design's frame rate (DESIGN.md "Light budget"): the camera's readout at the
// ROI, or the exposure with the motion-blur limit (fps <= calc::kMaxBlurOfPy / exposure); "-" without
// a light budget (no laser).
std::string fps_bound_of(const optimize::Candidate& c) {
  const auto& d = c.design;
  if (!(d.exposure_us > 0) || !c.pair.camera) return "-";
  const double readout = c.pair.camera->max_frame_rate_hz(std::clamp(d.roi_rows, 1, c.pair.camera->vres));
  return lts::calc::kMaxBlurOfPy * 1e6 / d.exposure_us < readout ? "exposure" : "readout";
}

nlohmann::json design_json(const optimize::Candidate& c, const catalog::Catalog& devices,
                           const optimize::PartInfo& part) {
  const auto& d = c.design;
  nlohmann::json j = {{"camera", d.camera_id},
                      {"lens", d.lens_id},
                      {"laser", d.laser_id},
                      {"axis", d.axis_id},
                      {"cameras", d.cameras},
                      {"standoff_mm", d.standoff_mm},
                      {"tilt_deg", d.tilt_deg},
                      {"roi_rows", {d.roi_first, d.roi_rows}},
                      {"frame_rate_hz", d.frame_rate_hz},
                      {"speed_mm_s", d.speed_mm_s},
                      {"accel_mm_s2", d.accel_mm_s2},
                      {"laser_height_mm", d.laser_height_mm},
                      {"feasible", c.feasible},
                      {"simulations", c.simulations},
                      {"nlopt_evals", c.nlopt_evals},
                      {"nlopt_result", c.nlopt_result}};
  if (c.pair.lens && c.pair.camera) {  // the aperture the scene uses (DESIGN.md "Optics")
    const optimize::Aperture a = optimize::choose_aperture(d, c.pair, part);
    j["f_number"] = a.f_number;
    j["dof_near_mm"] = a.dof_near_mm;
    j["dof_far_mm"] = std::isfinite(a.dof_far_mm) ? nlohmann::json(a.dof_far_mm) : nlohmann::json();
    j["dof_covers"] = a.covers;
    j["scheimpflug_deg"] = optimize::scheimpflug_deg(d, c.pair);
    j["rolling_skew_mm"] = optimize::rolling_skew_mm(d, c.pair);
  }
  if (!c.violation.empty()) j["violation"] = c.violation;
  j["shutter"] = c.pair.camera ? std::string(catalog::to_string(c.pair.camera->shutter)) : "";
  j["colour"] = c.pair.camera ? std::string(catalog::to_string(c.pair.camera->colour)) : "";
  j["line_pitch_px"] = {c.pair.line_pitch_u_px, c.pair.line_pitch_v_px};
  if (d.exposure_us > 0) {
    j["exposure_us"] = d.exposure_us;
    j["motion_blur_mm"] = lts::calc::motion_blur_mm(d.speed_mm_s, d.exposure_us);
  }
  j["fps_bound"] = fps_bound_of(c);
  j["estimate"] = {{"ps_x_mm", c.estimate.ps_x_mm}, {"ps_y_mm", c.estimate.ps_y_mm},
                   {"ps_z_mm", c.estimate.ps_z_mm}, {"cycle_time_s", c.estimate.cycle_time_s}};
  if (c.verified) {
    const auto& v = *c.verified;
    j["verified"] = {{"ps_x_mm", v.ps_x_mm}, {"ps_y_mm", v.ps_y_mm}, {"ps_z_mm", v.ps_z_mm},
                     {"ps_surface_mm", v.ps_surface_mm},
                     {"coverage", v.coverage},   {"cycle_time_s", v.cycle_time_s},
                     {"clearance_mm", v.clearance_mm < 1e300 ? nlohmann::json(v.clearance_mm) : nlohmann::json(nullptr)},
                     {"collision", v.collision}, {"points", v.points}, {"frames", v.frames}};
  }
  if (c.searched)
    j["searched"] = {{"ps_z_mm", c.searched->points > 0 ? nlohmann::json(c.searched->ps_z_mm) : nlohmann::json(nullptr)},
                     {"coverage", c.searched->coverage},
                     {"clearance_mm", c.searched->clearance_mm < 1e300 ? nlohmann::json(c.searched->clearance_mm) : nlohmann::json(nullptr)}};
  {
    const auto& s = c.stripe;  // DESIGN.md "Stripe noise from physics", at the working point
    auto opt = [](const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(nullptr); };
    j["stripe"] = {{"pixel_ps_z_mm", s.pixel_ps_z_mm},
                   {"speckle_sigma_z_mm", opt(s.speckle_sigma_z_mm)},
                   {"peak_sigma_z_mm", opt(s.peak_sigma_z_mm)},
                   {"peak_sigma_v_px", opt(s.peak_sigma_v_px)},
                   {"line_width_px", opt(s.line_width_px)},
                   {"blur_width_px", opt(s.blur_width_px)},
                   {"best_line_width_px", opt(s.best_line_width_px)},
                   {"best_line_width_mm", opt(s.best_line_width_mm)},
                   {"best_peak_sigma_v_px", opt(s.best_peak_sigma_v_px)},
                   {"best_peak_sigma_z_mm", opt(s.best_peak_sigma_z_mm)},
                   {"sin_u_obs", opt(s.sin_u_obs)},
                   {"binding_limit", std::string(calc::to_string(s.binding))}};
  }
  j["price_eur"] = c.price_eur ? nlohmann::json(*c.price_eur) : nlohmann::json(nullptr);
  j["unverified"] = unverified_parts(devices, c);
  return j;
}

// The devices of a design with the figures the report shows and where they come from.
nlohmann::json devices_json(const catalog::Catalog& devices, const optimize::Candidate& c) {
  nlohmann::json j;
  auto origin = [](nlohmann::json& e, const auto& d) {
    e["source"] = d.source;
    e["checked"] = d.checked.empty() ? nlohmann::json(nullptr) : nlohmann::json(d.checked);
    e["unverified"] = d.unverified;
    e["price_eur"] = d.price_eur ? nlohmann::json(*d.price_eur) : nlohmann::json(nullptr);
  };
  if (const catalog::Camera* cam = c.pair.camera) {
    nlohmann::json e = {{"id", cam->id}, {"vendor", cam->vendor}, {"model", cam->model}, {"sensor", cam->sensor},
                        {"hres", cam->hres}, {"vres", cam->vres}, {"pixel_um", cam->pixel_um},
                        {"fps_full_hz", cam->fps_full_hz}, {"shutter", std::string(catalog::to_string(cam->shutter))},
                        {"interface", cam->interface}, {"mount", cam->mount}};
    origin(e, *cam);
    j["camera"] = e;
  }
  if (const catalog::Lens* lens = c.pair.lens) {
    nlohmann::json e = {{"id", lens->id}, {"vendor", lens->vendor}, {"model", lens->model}, {"f_mm", lens->f_mm},
                        {"f_number", {lens->f_number_min, lens->f_number_max}}, {"image_circle_mm", lens->image_circle_mm},
                        {"mod_mm", lens->mod_mm}, {"mount", lens->mount}};
    origin(e, *lens);
    j["lens"] = e;
  }
  if (!c.design.laser_id.empty()) {
    const catalog::Laser& l = devices.laser(c.design.laser_id);
    nlohmann::json e = {{"id", l.id}, {"vendor", l.vendor}, {"model", l.model}, {"wavelength_nm", l.wavelength_nm},
                        {"fan_deg", l.fan_deg}, {"power_mw", l.power_mw}, {"line_width_mm", l.line_width_mm},
                        {"working_distance_mm", l.working_distance_mm}};
    origin(e, l);
    j["laser"] = e;
  }
  if (!c.design.axis_id.empty()) {
    const catalog::Axis& a = devices.axis(c.design.axis_id);
    nlohmann::json e = {{"id", a.id}, {"vendor", a.vendor}, {"model", a.model}, {"max_speed_mm_s", a.max_speed},
                        {"max_accel_mm_s2", a.max_accel}, {"repeatability_mm", a.repeatability}, {"travel_mm", a.travel}};
    origin(e, a);
    j["axis"] = e;
  }
  return j;
}

const char* const kAbout =
    "lts-design: which catalogue camera + lens, at what standoff, tilt, ROI rows and frame rate, measure the\n"
    "part with height resolution pz in the shortest cycle, and do they really cover it. Every pair that fits\n"
    "is sized in closed form (paper eqs. 12-14, triangulation model ps_z = PS_V / sin(tilt)); the most\n"
    "promising are refined with NLopt (COBYLA, constraints: simulated ps_z <= pz, coverage, clearance,\n"
    "frame rate at the ROI, axis speed) on a cheap simulation, and every ranked result is verified by the\n"
    "full-fidelity simulation. The part is centred on the table with its narrower side along the laser line.\n"
    "Default py (profile spacing along the scan): 5 x pz. Between two profiles a surface sloping up to 11 deg\n"
    "(tan = 0.2) then changes height by at most pz, so the profile spacing loses no more height detail than a\n"
    "pixel does; give --py for a denser grid (a square grid, py = ps_x, costs ps_x / (5 pz) more frames).\n"
    "py is the profile spacing as sensor vendors define it (speed / profile rate); the 3D spacing on surfaces\n"
    "sloping along the scan (about py / cos(slope)) is reported as ps_surf and can be required with --ps-surface.\n"
    "Every resolution is checked at the same statistic (p95 of the points unless --quantile) with the same\n"
    "tolerance as lts-sim's [requirements]; the target is the surface a sensor can reach (--target).\n"
    "Exit status: 0 ranked, 2 bad input, 3 no pair feasible.";

// The command line, as given (defaults: optimize::DesignRequest's).
struct Options {
  std::string part_path, catalog_dir, json_path, out_dir, pareto_path, report_path, rig = "single", objective = "time";
  std::string cameras, lenses, laser, axis, target = "reachable", orient = "auto";
  double pz = 0, coverage = 0.99;
  std::optional<double> py, px, ps_surface;
  std::string nlopt_algorithm = "cobyla";
  static inline const optimize::DesignRequest defaults{};
  int top = 10, threads = 0, refine_pairs = defaults.refine_pairs, max_evals = defaults.max_evals;
  int screen_pairs = defaults.screen_pairs;
  std::uint64_t seed = 1;
  double quantile = defaults.quantile;
  double standoff_min = defaults.standoff_min_mm, standoff_max = defaults.standoff_max_mm;
  double tilt_min = defaults.tilt_min_deg, tilt_max = defaults.tilt_max_deg;
  double view_max = defaults.view_max_deg, incidence_max = defaults.incidence_max_deg;
  std::vector<double> envelope{defaults.envelope_mm.x(), defaults.envelope_mm.y(), defaults.envelope_mm.z()};
  int per_camera = defaults.per_camera;
  bool mono = false, global_shutter = false;
  std::string vendors;
  std::vector<double> housing{40, 40, 90};
  double clearance = 5;
  bool no_refine = false, quiet = false, no_scheimpflug = false;
  std::optional<double> sigma_z, f_number, snr;
  double speckle_contrast = 1;
  std::string peak = "cog";
  std::string units, up;
  double scale = 1;
  std::optional<double> deflection;
  std::vector<double> rotate_deg{0, 0, 0};
  bool list_groups = false;
  std::string max_memory;
};

// The options of the request: the part, the resolution and noise asked, the station's limits and
// the search. The order is --help's.
void define_request_options(CLI::App& app, Options& o) {
  app.add_option("--part", o.part_path, "part file: STEP, IGES (also .gz), OBJ, STL, PLY, glTF, ...")->required();
  app.add_option("--pz", o.pz, "height resolution to reach, mm (ps_z <= pz, p95 over the points); required");
  // The stripe's noise from physics (DESIGN.md "Stripe noise from physics").
  app.add_option("--sigma-z", o.sigma_z, "largest height noise, mm: drop designs whose binding sigma_z (speckle or peak "
                                       "detection, at the working point) exceeds it");
  app.add_option("--f-number", o.f_number, "lens F-number N of every design, for its depth of field, exposure and speckle (default: per design, the "
                 "smallest N in the lens' range whose depth of field holds the heights the ROI sees)");
  apps::add_speckle_contrast_option(app, o.speckle_contrast);
  app.add_option("--snr", o.snr, "the line peak's SNR (default: each camera's light budget, half its full well)");
  app.add_option("--peak", o.peak, "peak detector for the peak sigma_z: cog (default), gauss or zero")
      ->check(CLI::IsMember({"cog", "gauss", "zero"}));
  app.add_option("--units", o.units, "the part file's length unit (default: the format's: glTF and IFC m, STEP/IGES the "
                                   "file's own, else mm)")
      ->check(CLI::IsMember({"mm", "cm", "m", "in"}));
  app.add_option("--up", o.up, "the part file's up axis (default: glTF y, else z)")->check(CLI::IsMember({"z", "y"}));
  app.add_option("--rotate-deg", o.rotate_deg, "rotate the part (after --units, --up) by X Y Z deg, R = Rz Ry Rx, before "
                                             "it is placed on the table")
      ->expected(3);
  app.add_option("--scale", o.scale, "scale the part (after --units) by this factor")->check(CLI::PositiveNumber);
  app.add_option("--deflection", o.deflection, "STEP/IGES tessellation: largest chord distance, mm (default pz / 4)")
      ->check(CLI::PositiveNumber);
  app.add_flag("--list-groups", o.list_groups, "print the part's groups (triangles, area, bounding box, mm) and exit");
  app.add_option("--py", o.py, "profile spacing along the scan, mm (default: 5 x pz, see above)");
  app.add_option("--nlopt", o.nlopt_algorithm, "NLopt algorithm: cobyla (default), bobyqa or direct-l (in AUGLAG), isres");
  app.add_option("--px", o.px, "lateral resolution limit, mm (ps_x <= px; default: none)");
  app.add_option("--ps-surface", o.ps_surface, "3D point spacing on the surface along the scan, mm (default: none)");
  app.add_option("--quantile", o.quantile, "statistic of every resolution check over the points (default 0.95)")
      ->check(CLI::Range(0.5, 1.0));
  app.add_option("--coverage", o.coverage, "least fraction of the target surface covered (default 0.99)");
  app.add_option("--target", o.target,
                 "coverage target: reachable (the surface a sensor can reach: laser from above, a view within the "
                 "view cone, unobstructed) | up | all | group names, comma separated (default reachable)");
  app.add_option("--standoff-min", o.standoff_min, fmt::format("least camera standoff, mm (default {:g})", o.standoff_min));
  app.add_option("--standoff-max", o.standoff_max, fmt::format("largest camera standoff, mm (default {:g})", o.standoff_max));
  app.add_option("--tilt-min", o.tilt_min, fmt::format("least camera tilt from the laser plane, deg (default {:g})", o.tilt_min));
  app.add_option("--tilt-max", o.tilt_max, fmt::format("largest camera tilt from the laser plane, deg (default {:g})", o.tilt_max));
  app.add_option("--view-max-deg", o.view_max,
                 "largest angle between the surface normal and the camera's view ray, deg (default 90: none)");
  app.add_option("--incidence-max-deg", o.incidence_max,
                 "largest angle between the surface normal and the laser ray, deg (default 90: none)");
  app.add_option("--envelope-mm", o.envelope,
                 fmt::format("box the camera(s) and laser with their housings must fit in, mm: x y centred on the part, "
                             "z from the table (default {:g} {:g} {:g}; 0 0 0: none)",
                             o.envelope[0], o.envelope[1], o.envelope[2]))
      ->expected(3);
  app.add_option("--per-camera", o.per_camera, "designs per camera model in the ranking (default 1; 0: every lens variant)")
      ->check(CLI::Range(0, 1000));
  app.add_flag("--mono", o.mono, "mono cameras only");
  app.add_flag("--global-shutter", o.global_shutter, "global-shutter cameras only");
  app.add_option("--vendor", o.vendors, "camera vendors to consider, comma separated (default: all)");
  app.add_option("--rig", o.rig, "single (one camera) | dual (two, both sides of the laser, paper Fig. 9)")
      ->check(CLI::IsMember({"single", "dual"}));
  app.add_option("--cameras", o.cameras, "camera IDs to consider, comma separated (default: all)");
  app.add_option("--lenses", o.lenses, "lens IDs to consider, comma separated (default: all)");
  app.add_option("--laser", o.laser, "laser ID for every design (default: each design's from the catalogue: noise within pz, then the objective)");
  app.add_option("--axis", o.axis, "linear axis ID (default: each linear/conveyor axis, the best per pair)");
  app.add_option("--orient", o.orient, "part on the table: auto (narrower side along the laser line) | as-is | rotate")
      ->check(CLI::IsMember({"auto", "as-is", "rotate"}));
  app.add_option("--objective", o.objective, "time (cycle time) | price (catalogue prices, then time); either way, designs whose speckle or peak sigma_z exceeds pz rank after those within it, by that sigma_z")
      ->check(CLI::IsMember({"time", "price"}));
  app.add_option("--top", o.top, "rows of the ranked table (default 10)")->check(CLI::Range(1, 1000));
  app.add_option("--seed", o.seed, "seed (NLopt, scene noise); the same seed gives the same ranking");
  app.add_option("--housing-mm", o.housing, "housing box per device, mm (x y z; 0 0 0: no collision model)")
      ->expected(3);
  app.add_option("--clearance-mm", o.clearance, "least clearance between housings and the part, mm (default 5)");
  app.add_option("--screen-pairs", o.screen_pairs,
                 fmt::format("pairs screened by one cheap simulation, best estimates first (default {})", o.screen_pairs))
      ->check(CLI::Range(0, 100000));
  app.add_option("--refine-pairs", o.refine_pairs,
                 fmt::format("screened pairs refined with NLopt (default {})", o.refine_pairs))
      ->check(CLI::Range(0, 10000));
  app.add_option("--max-evals", o.max_evals, fmt::format("NLopt evaluations per pair (default {})", o.max_evals))
      ->check(CLI::Range(1, 100000));
  app.add_flag("--no-refine", o.no_refine, "closed-form designs only (still verified by simulation)");
  app.add_flag("--no-scheimpflug", o.no_scheimpflug,
               "no tilted sensors (by default a lens with a Scheimpflug adapter tilts its sensor onto the laser plane)");
}

// The options of the outputs and the run.
void define_output_options(CLI::App& app, Options& o) {
  app.add_option("--json", o.json_path, "write the ranking, dropped pairs and settings as JSON");
  app.add_option("--out", o.out_dir, "folder: the winner's scene.toml (lts-sim runs it) and that run's outputs "
                                   "(replaced as a whole set; other files in it are kept)");
  apps::add_max_memory_option(app, o.max_memory);
  app.add_option("--pareto", o.pareto_path, "speed-accuracy front as SVG (and the CSV beside it)");
  app.add_option("--report", o.report_path, "one self-contained HTML file: the request, the ranking and its margins, the "
                                          "winner's station to scale, its coverage maps, the front, a 3D view");
  apps::add_catalog_and_threads_options(app, o.catalog_dir, o.threads);
  apps::add_quiet_flag(app, o.quiet);
}

// The request, checked (values, IDs, vendors) before the part is loaded. Sets --py's default.
optimize::DesignRequest build_request(Options& o, std::size_t memory_budget, bool bar,
                                      const catalog::Catalog& devices) {
  optimize::DesignRequest q;
  q.pz_mm = o.pz;
  q.algorithm = o.nlopt_algorithm;
  if (!o.py) o.py = 5 * o.pz;  // the default profile spacing (--help says why)
  q.py_mm = o.py;
  q.px_mm = o.px;
  q.ps_surface_mm = o.ps_surface;
  q.sigma_z_mm = o.sigma_z;
  q.f_number = o.f_number;
  q.speckle_contrast = o.speckle_contrast;
  q.snr = o.snr;
  q.peak = calc::parse_peak_detector(o.peak);
  q.quantile = o.quantile;
  q.standoff_min_mm = o.standoff_min;
  q.standoff_max_mm = o.standoff_max;
  q.tilt_min_deg = o.tilt_min;
  q.tilt_max_deg = o.tilt_max;
  q.view_max_deg = o.view_max;
  q.incidence_max_deg = o.incidence_max;
  if (o.envelope.size() != 3) throw optimize::RequestError("--envelope-mm: give three sizes (x y z)");
  q.envelope_mm = Eigen::Vector3d(o.envelope[0], o.envelope[1], o.envelope[2]);
  q.per_camera = o.per_camera;
  q.mono_only = o.mono;
  q.global_shutter_only = o.global_shutter;
  q.vendors = split(o.vendors);
  q.coverage_min = o.coverage;
  q.coverage_target = o.target;
  q.rig = o.rig == "dual" ? optimize::Rig::dual : optimize::Rig::single;
  q.camera_ids = split(o.cameras);
  q.lens_ids = split(o.lenses);
  q.laser_id = o.laser;
  q.axis_id = o.axis;
  q.objective = o.objective == "price" ? optimize::Objective::price : optimize::Objective::cycle_time;
  q.top = o.top;
  q.orient = o.orient;
  q.seed = o.seed;
  if (o.housing.size() != 3) throw optimize::RequestError("--housing-mm: give three sizes (x y z)");
  q.housing.size_mm = Eigen::Vector3d(o.housing[0], o.housing[1], o.housing[2]);
  q.housing.clearance_mm = o.clearance;
  q.threads = o.threads;
  q.max_memory_bytes = memory_budget;
  q.refine_pairs = o.refine_pairs;
  q.screen_pairs = o.screen_pairs;
  q.max_evals = o.max_evals;
  q.refine = !o.no_refine;
  q.scheimpflug = !o.no_scheimpflug;
  if (bar)
    q.progress = [](double f, const std::string& what) {
      const int w = 30, n = static_cast<int>(f * w);
      std::fprintf(stderr, "\r\033[K[%s%s] %3d%% %.50s", std::string(n, '#').c_str(), std::string(w - n, ' ').c_str(),
                   static_cast<int>(100 * f), what.c_str());
      std::fflush(stderr);
    };
  if (!o.list_groups) q.check(devices);
  return q;
}

// The part as the search sees it: in mm, Z-up, with --scale and --rotate-deg applied.
struct LoadedPart {
  sim::PartUnits part_units;
  sim::PartReport part_report;
  sim::Mesh part;
  Eigen::Matrix3d R_user;  // --rotate-deg
};

LoadedPart load_design_part(const Options& o) {
  // The part file in mm, Z-up (units and up axis said or the format's), then --scale and --rotate-deg.
  sim::PartUnits part_units{o.units, o.up, o.deflection ? *o.deflection : (o.pz > 0 ? o.pz / 4 : 0)};
  part_units.max_memory_bytes = o.max_memory.empty() ? 0 : sim::parse_memory_size(o.max_memory);  // the mesher's
  sim::PartReport part_report;
  // --deflection (and pz / 4) is meant in the part after --scale: the file's at deflection / scale
  // (DESIGN.md "CAD import and units"); part_units keeps the asked one, as the scene writes it.
  sim::PartUnits file_units = part_units;
  file_units.deflection_mm /= o.scale;
  sim::Mesh part = sim::load_part(o.part_path, file_units, &part_report);
  for (const auto& line : part.repairs.messages(part.name)) std::fprintf(stderr, "lts-design: %s\n", line.c_str());
  const Eigen::Vector3d user_rotate_deg(o.rotate_deg[0], o.rotate_deg[1], o.rotate_deg[2]);
  const Eigen::Matrix3d R_user = sim::rotation_xyz_deg(user_rotate_deg);
  for (auto& v : part.vertices_mm) v = R_user * (o.scale * v);
  return LoadedPart{part_units, std::move(part_report), std::move(part), R_user};
}

// One line on the part (its size and units), a warning when the size suggests another unit.
void print_part(const Options& o, const LoadedPart& lp) {
  const sim::PartReport& pr = lp.part_report;
  const Eigen::Vector3d size = lp.part.bounds().sizes();
  const double deflection_mm = lp.part_units.deflection_mm > 0 ? lp.part_units.deflection_mm : 0.0;
  std::printf("part: %s: %zu triangles, %zu groups; units %s (%s), %s up%s; size %.4g x %.4g x %.4g mm\n",
              o.part_path.c_str(), lp.part.triangles.size(), lp.part.group_names.size(), pr.units.c_str(),
              pr.units_source.c_str(), pr.up.c_str(),
              pr.cad ? fmt::format(", tessellated at {:.4g} mm", deflection_mm).c_str() : "", size.x(), size.y(),
              size.z());
  const std::string w = sim::size_warning(size, pr.units);
  if (!w.empty()) std::fprintf(stderr, "lts-design: warning: %s: %s\n", o.part_path.c_str(), w.c_str());
}

// The statistic of the resolution checks, as the tables name it.
std::string stat_label(double quantile) { return quantile == 0.95 ? "p95" : fmt::format("q{:g}", 100 * quantile); }

// The header: the request, the station's limits and the target.
void print_header(const Options& o, const optimize::DesignRequest& q, const optimize::DesignReport& r) {
  const std::string stat = stat_label(o.quantile);
  std::string filters;
  if (o.mono) filters += ", mono";
  if (o.global_shutter) filters += ", global shutter";
  if (!o.vendors.empty()) filters += ", vendor " + o.vendors;
  std::printf("lts-design: %s, pz %.4g mm, py %s%s%s (%s), coverage >= %.4g of \"%s\", %s rig; standoff %g-%g mm, "
              "tilt %g-%g deg, view <= %g deg, incidence <= %g deg, envelope %s%s; %d pairs, %d sized, %d refined, "
              "%d simulations, %.1f s\n",
              o.part_path.c_str(), o.pz, o.py ? fmt::format("{:.4g} mm", *o.py).c_str() : "= ps_x",
              o.px ? fmt::format(", px {:.4g} mm", *o.px).c_str() : "",
              (std::string(o.ps_surface ? fmt::format(", ps_surface {:.4g} mm", *o.ps_surface) : "") +
               (o.sigma_z ? fmt::format(", sigma_z {:.4g} mm", *o.sigma_z) : ""))
                  .c_str(),
              stat.c_str(), o.coverage,
              o.target.c_str(), o.rig.c_str(), o.standoff_min, o.standoff_max, o.tilt_min, o.tilt_max, o.view_max, o.incidence_max,
              q.envelope_mm.isZero() ? "none" : fmt::format("{:g} x {:g} x {:g} mm", o.envelope[0], o.envelope[1], o.envelope[2]).c_str(),
              filters.c_str(), r.pairs_considered, r.pairs_sized, r.pairs_refined, r.simulations, r.seconds);
  std::printf("target: %.1f mm2%s; %s\n", r.target_area_mm2,
              o.target == "reachable" ? fmt::format(", unreachable {:.1f} mm2", r.unreachable_area_mm2).c_str() : "",
              o.per_camera > 0 ? fmt::format("best {} per camera model (--per-camera 0: every lens)", o.per_camera).c_str()
                             : "every lens variant");
}

// The ranked table, the time and the dropped pairs.
// When the first design's stripe noise exceeds pz (so every ranked design's does, the ranking's
// order): which limit it is, and what would lower it (DESIGN.md "Stripe noise from physics", "The
// binding limit"): for the peak detector the line width that would leave it its least sigma, for
// speckle the aperture and the triangulation angle.
void print_noise_note(const optimize::DesignReport& r, const optimize::DesignRequest& q) {
  if (r.ranked.empty() || !optimize::noise_above_pz(r.ranked.front(), q)) return;
  const calc::WorkingPointNoise& s = r.ranked.front().stripe;
  std::printf("note: no ranked design measures to pz %.4g mm in noise; #1's %s sigma_z is %.4f mm (%.1f x pz)", q.pz_mm,
              std::string(calc::to_string(s.binding)).c_str(), s.sigma_z_mm, s.sigma_z_mm / q.pz_mm);
  if (s.binding == calc::BindingLimit::peak && s.line_width_px && s.best_line_width_px)
    std::printf(": its line is %.2f px wide on the sensor (sigma_v %.3f px); a line %.2f mm wide at the part "
                "(%.2f px) would leave sigma_v %.3f px, sigma_z %.4f mm%s",
                *s.line_width_px, s.peak_sigma_v_px.value_or(0), *s.best_line_width_mm, *s.best_line_width_px,
                s.best_peak_sigma_v_px.value_or(0), s.best_peak_sigma_z_mm.value_or(0),
                *s.best_line_width_px > *s.line_width_px ? ", but averages the surface over that width along the scan"
                                                         : "");
  // The next limit once the line is at its best width: speckle, when it is above pz too.
  if (s.binding == calc::BindingLimit::peak && s.speckle_sigma_z_mm && s.best_peak_sigma_z_mm &&
      *s.speckle_sigma_z_mm > *s.best_peak_sigma_z_mm && !sim::within_max(*s.speckle_sigma_z_mm, q.pz_mm))
    std::printf("; speckle (%.4f mm) would then bind: it falls as the aperture opens (smaller N) and the triangulation "
                "angle grows",
                *s.speckle_sigma_z_mm);
  else if (s.binding == calc::BindingLimit::speckle)
    std::printf(": speckle falls as the aperture opens (smaller N) and the triangulation angle grows");
  std::printf("; --sigma-z MM makes noise a requirement\n");
}

void print_table(const optimize::DesignReport& r, const catalog::Catalog& devices, const optimize::DesignRequest& q) {
  if (!r.ranked.empty()) {
    // Columns as wide as the longest ID they show.
    int wc = 6, wl = 4, wlaser = 5, waxis = 4;
    for (const auto& c : r.ranked) {
      wc = std::max(wc, static_cast<int>(c.design.camera_id.size()));
      wl = std::max(wl, static_cast<int>(c.design.lens_id.size()));
      wlaser = std::max(wlaser, static_cast<int>(c.design.laser_id.size()));
      waxis = std::max(waxis, static_cast<int>(c.design.axis_id.size()));
    }
    std::printf("%3s  %-*s %-*s %-7s %-6s %-*s %-*s %8s %6s %9s %5s %13s %7s %7s %7s %-8s %6s %6s %7s %6s %7s %7s %7s %8s %8s %8s %-7s %7s %8s %6s  %s\n",
                "#", wc, "camera", wl, "lens", "shutter", "colour", wlaser, "laser", waxis, "axis", "stand_mm", "tilt",
                "roi_rows", "N", "dof_mm", "sch_deg", "fps_hz", "v_mm_s", "fps_by", "exp_us", "blur", "skew_mm", "cover", "ps_x", "ps_y", "ps_z",
                "ps_surf", "speckle", "peak_z", "binds", "cycle_s", "clear_mm", "EUR", "unverified");
    int i = 0;
    for (const auto& c : r.ranked) {
      const auto& d = c.design;
      const auto& v = *c.verified;
      const catalog::Camera& cam = *c.pair.camera;
      const std::string unverified = unverified_parts(devices, c);
      const optimize::Aperture a = optimize::choose_aperture(d, c.pair, r.part);
      const std::string dof = fmt::format("{:.1f}-{}", a.dof_near_mm,
                                          std::isfinite(a.dof_far_mm) ? fmt::format("{:.1f}", a.dof_far_mm) : "inf");
      const std::string exp_us = d.exposure_us > 0 ? fmt::format("{:.1f}", d.exposure_us) : "-";
      const std::string blur =
          d.exposure_us > 0 ? fmt::format("{:.4f}", lts::calc::motion_blur_mm(d.speed_mm_s, d.exposure_us)) : "-";
      auto opt_mm = [](const std::optional<double>& x) { return x ? fmt::format("{:.4f}", *x) : std::string("-"); };
      std::printf("%3d  %-*s %-*s %-7s %-6s %-*s %-*s %8.1f %6.2f %4d+%-4d %5.1f %13s %7.2f %7.1f %7.2f %-8s %6s %6s %7.4f %6.4f "
                  "%7.4f %7.4f %7.4f %8.4f %8s %8s %-7s %7.3f %8s %6s  %s\n",
                  ++i, wc, d.camera_id.c_str(), wl, d.lens_id.c_str(),
                  std::string(catalog::to_string(cam.shutter)).c_str(),
                  cam.colour == catalog::Colour::mono ? "mono" : "colour", wlaser,
                  d.laser_id.empty() ? "-" : d.laser_id.c_str(), waxis, d.axis_id.empty() ? "-" : d.axis_id.c_str(),
                  d.standoff_mm, d.tilt_deg, d.roi_first, d.roi_rows, a.f_number, dof.c_str(),
                  optimize::scheimpflug_deg(d, c.pair), d.frame_rate_hz, d.speed_mm_s, fps_bound_of(c).c_str(),
                  exp_us.c_str(), blur.c_str(), optimize::rolling_skew_mm(d, c.pair), v.coverage,
                  v.ps_x_mm, v.ps_y_mm, v.ps_z_mm, v.ps_surface_mm, opt_mm(c.stripe.speckle_sigma_z_mm).c_str(),
                  opt_mm(c.stripe.peak_sigma_z_mm).c_str(), std::string(calc::to_string(c.stripe.binding)).c_str(),
                  v.cycle_time_s,
                  v.clearance_mm < 1e300 ? fmt::format("{:.1f}", v.clearance_mm).c_str() : "-",
                  price_text(c.price_eur).c_str(), unverified.empty() ? "-" : unverified.c_str());
    }
  }
  print_noise_note(r, q);
  std::printf("time: %.1f s total; simulation %.1f s searching, %.1f s verifying; BVH %.2f s\n", r.seconds,
              r.search_seconds, r.verify_seconds, r.build_seconds);
  if (!r.dropped.empty() || !r.filtered.empty()) {
    std::printf("dropped:\n");
    for (const auto& [reason, n] : r.filtered) std::printf("  %5d  cameras: %s\n", n, reason.c_str());
    for (const auto& [reason, n] : r.dropped) std::printf("  %5d  %s\n", n, reason.c_str());
  }
}

// The --json document; the report shows it too (empty without --json and --report).
nlohmann::json design_document(const Options& o, const optimize::DesignRequest& q, const optimize::DesignReport& r,
                               const catalog::Catalog& devices, const LoadedPart& lp) {
  nlohmann::json j;  // the --json document; the report shows it too
  if (!o.json_path.empty() || !o.report_path.empty()) {
    j["settings"] = {{"part", o.part_path},
                     {"pz_mm", o.pz},
                     {"py_mm", o.py ? nlohmann::json(*o.py) : nlohmann::json("ps_x")},
                     {"px_mm", o.px ? nlohmann::json(*o.px) : nlohmann::json(nullptr)},
                     {"ps_surface_mm", o.ps_surface ? nlohmann::json(*o.ps_surface) : nlohmann::json(nullptr)},
                     {"sigma_z_mm", o.sigma_z ? nlohmann::json(*o.sigma_z) : nlohmann::json(nullptr)},
                     {"f_number", o.f_number ? nlohmann::json(*o.f_number) : nlohmann::json("per design: depth of field")},
                     {"speckle_contrast", o.speckle_contrast},
                     {"snr", o.snr ? nlohmann::json(*o.snr) : nlohmann::json("light budget")},
                     {"peak", o.peak},
                     {"quantile", o.quantile},
                     {"coverage", o.coverage},
                     {"target", o.target},
                     {"rig", o.rig},
                     {"standoff_mm", {o.standoff_min, o.standoff_max}},
                     {"tilt_deg", {o.tilt_min, o.tilt_max}},
                     {"view_max_deg", o.view_max},
                     {"incidence_max_deg", o.incidence_max},
                     {"envelope_mm", o.envelope},
                     {"per_camera", o.per_camera},
                     {"mono", o.mono},
                     {"global_shutter", o.global_shutter},
                     {"vendors", q.vendors},
                     {"cameras", q.camera_ids},
                     {"lenses", q.lens_ids},
                     {"laser", o.laser},
                     {"axis", o.axis},
                     {"objective", o.objective},
                     {"orient", o.orient},
                     {"top", o.top},
                     {"seed", o.seed},
                     {"housing_mm", o.housing},
                     {"clearance_mm", o.clearance},
                     {"screen_pairs", o.screen_pairs},
                     {"refine_pairs", o.refine_pairs},
                     {"max_evals", o.max_evals},
                     {"refine", !o.no_refine},
                     {"catalog", o.catalog_dir.empty() ? "builtin" : o.catalog_dir},
                     {"units", lp.part_report.units},
                     {"up", lp.part_report.up},
                     {"scale", o.scale},
                     {"rotate_deg", o.rotate_deg},
                     {"deflection_mm", lp.part_report.cad ? nlohmann::json(lp.part_units.deflection_mm) : nlohmann::json(nullptr)}};
    j["part"] = {{"rotate_deg", {r.part.placement.rotate_deg.x(), r.part.placement.rotate_deg.y(), r.part.placement.rotate_deg.z()}},
                 {"translate_mm", {r.part.placement.translate_mm.x(), r.part.placement.translate_mm.y(), r.part.placement.translate_mm.z()}},
                 {"width_x_mm", r.part.width_x_mm}, {"length_y_mm", r.part.length_y_mm},
                 {"target_z_mm", {r.part.target_z_min_mm, r.part.target_z_max_mm}},
                 {"target_area_mm2", r.target_area_mm2}, {"unreachable_area_mm2", r.unreachable_area_mm2}};
    j["ranked"] = nlohmann::json::array();
    for (const auto& c : r.ranked) j["ranked"].push_back(design_json(c, devices, r.part));
    j["infeasible"] = nlohmann::json::array();
    for (const auto& c : r.infeasible) j["infeasible"].push_back(design_json(c, devices, r.part));
    if (r.nearest) j["nearest"] = design_json(*r.nearest, devices, r.part);
    j["dropped"] = r.dropped;
    j["filtered_cameras"] = r.filtered;
    j["pairs"] = {{"considered", r.pairs_considered}, {"sized", r.pairs_sized}, {"refined", r.pairs_refined}};
    j["simulations"] = r.simulations;
    j["seconds"] = r.seconds;
    if (!r.no_feasible_message.empty()) j["no_feasible"] = r.no_feasible_message;
    if (!o.json_path.empty()) write_file(o.json_path, j.dump(2) + "\n");
  }
  return j;
}

// What the stages after the search share.
struct Job {
  const Options& o;
  const catalog::Catalog& devices;
  const optimize::DesignRequest& q;
  const LoadedPart& lp;
  const optimize::DesignReport& r;
  std::size_t memory_budget;
};

// The scene a design is, with the part file loaded as given: its units and up axis, and
// --rotate-deg and --scale folded into the placement (p_table = R_design (R_user (s p)) + t).
sim::Scene design_scene(const Job& job, const optimize::Candidate& best, const fs::path& mesh) {
  const Options& o = job.o;
  sim::Scene scene = optimize::make_scene(best.design, best.pair, job.r.part, job.q, mesh);
  scene.part_units = job.lp.part_units;
  if (!job.lp.part_report.cad) scene.part_units.deflection_mm = 0;
  scene.part.scale *= o.scale;
  const Eigen::Matrix3d R = sim::rotation_xyz_deg(scene.part.rotate_deg) * job.lp.R_user;
  const Eigen::Vector3d zyx = R.eulerAngles(2, 1, 0) * (180.0 / M_PI);  // R = Rz(z) Ry(y) Rx(x)
  scene.part.rotate_deg = Eigen::Vector3d(zyx[2], zyx[1], zyx[0]);
  scene.requirements.pz_mm = o.pz;
  if (o.py) scene.requirements.py_mm = *o.py;
  if (o.px) scene.requirements.px_mm = *o.px;
  if (o.ps_surface) scene.requirements.ps_surface_mm = *o.ps_surface;
  scene.requirements.quantile = o.quantile;
  scene.requirements.coverage = o.coverage;
  return scene;
}

// The drawn run of the report: the --out run, or one made for the report.
struct Shown {
  std::optional<sim::PreparedScene> prepared;
  std::optional<sim::ScanResult> result;
  std::optional<sim::Scene> scene;
};

// The chosen design's run for the report, made here (--out did not make it): the part as loaded,
// not read again, placed as the optimizer places it (make_scene).
void run_for_report(const Job& job, const optimize::Candidate& chosen, Shown& s) {
  s.scene = design_scene(job, chosen, fs::absolute(job.o.part_path));
  const sim::Scene placed = optimize::make_scene(chosen.design, chosen.pair, job.r.part, job.q, {});
  sim::PreparedScene& p = s.prepared.emplace();
  p.simulator = std::make_unique<sim::Simulator>(job.lp.part, placed.part, std::vector<sim::Mesh>{}, placed.coverage,
                                                 job.o.threads);
  sim::ScanSetup setup = sim::scan_setup(*s.scene, *p.simulator);
  p.cameras = std::move(setup.cameras), p.laser = setup.laser, p.trajectory = std::move(setup.trajectory);
  apps::check_scan_memory(sim::estimate_scan_memory(*p.simulator, p.cameras, p.trajectory, sim::ScanOptions{}),
                          job.memory_budget, "--report", false);
  sim::ScanOptions so;
  so.quantile = job.o.quantile;
  s.result.emplace(p.simulator->scan(p.cameras, p.laser, p.trajectory, s.scene->housing, so));
}

// --report: the request, the ranking and the chosen design's run (made here unless --out made it).
void write_report(const Job& job, nlohmann::json& j, const optimize::Candidate* chosen, Shown& s) {
  const Options& o = job.o;
  if (o.report_path.empty()) return;
  if (chosen && !s.prepared) run_for_report(job, *chosen, s);
  apps::report::Input in;
  in.program = "lts-design";
  in.title = o.part_path + (job.r.ranked.empty() ? " (nothing feasible; the nearest miss drawn)" : "");
  in.request = j["settings"];
  in.part = j["part"];
  in.ranked = j["ranked"];
  in.infeasible = j["infeasible"];
  if (j.contains("nearest")) in.nearest = j["nearest"];
  in.extra = {{"pairs", j["pairs"]}, {"simulations", j["simulations"]}, {"seconds", j["seconds"]},
              {"dropped", j["dropped"]}, {"filtered_cameras", j["filtered_cameras"]}};
  if (j.contains("no_feasible")) in.extra["no_feasible"] = j["no_feasible"];
  in.pareto_svg = optimize::pareto_svg(job.r.pareto, o.pz, !job.r.ranked.empty() ? job.r.ranked.front().pair.label() : "");
  if (chosen) {
    in.devices = devices_json(job.devices, *chosen);
    nlohmann::json mj = sim::metrics_json(s.result->metrics);
    nlohmann::json req = nlohmann::json::object();
    for (const auto& c : sim::check_requirements(s.result->metrics, s.scene->requirements, s.scene->housing))
      req[c.name] = {{"pass", c.pass}, {"detail", c.detail}};
    mj["requirements"] = req;
    in.metrics = mj;
    apps::report::Run run;
    run.simulator = s.prepared->simulator.get();
    run.cameras = &s.prepared->cameras;
    run.laser = &s.prepared->laser;
    run.trajectory = &s.prepared->trajectory;
    run.result = &*s.result;
    run.housing = s.scene->housing;
    if (!job.q.envelope_mm.isZero()) run.envelope_mm = job.q.envelope_mm;
    run.working_point_rig_mm = job.r.part.working_point_mm;
    run.coverage_target = o.target;
    in.run = run;
  }
  apps::report::write(o.report_path, in);
}

// --out: the winner (or, with nothing feasible, the nearest miss, for inspection) as a scene file,
// read back and run exactly as lts-sim would, and one line on that run. The scene is written into
// the set's staging folder (a sibling of --out: the mesh's relative path holds in both) and read
// back from there.
void write_out(const Job& job, const fs::path& out_path, const optimize::Candidate& best, Shown& s) {
  sim::OutputSet out(out_path, "lts-design");
  const fs::path mesh_rel = fs::relative(fs::absolute(job.o.part_path), out_path);
  const fs::path scene_path = out_path / "scene.toml";
  const std::string scene_text = sim::scene_to_toml(design_scene(job, best, mesh_rel));
  out.add("scene.toml", [&](std::ostream& os) { os << scene_text; });
  const sim::Scene& back = s.scene.emplace(sim::read_scene(out.staging_dir() / "scene.toml", job.devices));
  const sim::PreparedScene& p = s.prepared.emplace(sim::prepare_scene(back, job.o.threads));
  apps::check_scan_memory(sim::estimate_scan_memory(*p.simulator, p.cameras, p.trajectory, sim::ScanOptions{}),
                          job.memory_budget, scene_path.string(), false);
  sim::ScanOptions scan_options;
  scan_options.quantile = back.requirements.quantile;
  const sim::ScanResult& result =
      s.result.emplace(p.simulator->scan(p.cameras, p.laser, p.trajectory, back.housing, scan_options));
  // points.ply measured block by block as it is written, as lts-sim does.
  const sim::MeasureRange measure = [&](std::size_t first, std::size_t last, sim::MeasuredPoint* dst) {
    p.simulator->measure_range(result, p.cameras, p.laser, p.trajectory, back.noise, back.noise.seed, first, last, dst);
  };
  out.add("points.ply", [&](std::ostream& os) { sim::write_points_ply(os, result, measure, p.cameras); }, true);
  out.add("sensor.json", [&](std::ostream& os) { os << sim::sensor_json(p.cameras, p.laser).dump(2) << "\n"; });
  out.add("coverage.ply", [&](std::ostream& os) { sim::write_coverage_ply(os, *p.simulator, result); }, true);
  out.add("metrics.json", [&](std::ostream& os) { os << sim::metrics_json(result.metrics).dump(2) << "\n"; });
  {
    const apps::CommitGuard guard;  // interruption cleanup (output_run.hpp)
    out.commit();
  }
  // lts-sim's own requirement checks on that run (sim::check_requirements).
  std::string failed;
  for (const auto& c : sim::check_requirements(result.metrics, back.requirements, back.housing))
    if (!c.pass) failed += (failed.empty() ? "" : ", ") + c.detail;
  const auto& m = result.metrics;
  std::printf("%s: %s (lts-sim %s: coverage %.4f, ps_x %.4f, ps_y %.4f, ps_z %.4f, ps_surface %.4f mm %s, cycle "
              "%.3f s; requirements %s)\n",
              job.r.ranked.empty() ? "nearest miss" : "winner", scene_path.string().c_str(), scene_path.string().c_str(),
              m.coverage_fraction, m.ps_x_mm.at_q, m.ps_y_mm.at_q, m.ps_z_mm.at_q, m.ps_surface_mm.at_q,
              stat_label(job.o.quantile).c_str(), m.cycle_time_s, failed.empty() ? "pass" : ("FAIL: " + failed).c_str());
}

// The stages in order: options, output lock and checks, request, part, search, tables, documents,
// --out and --report.
int run(int argc, char** argv) {
  CLI::App app{kAbout};
  Options o;
  define_request_options(app, o);
  define_output_options(app, o);
  if (const std::optional<int> done = apps::parse_command_line(app, argc, argv, "lts-design")) return *done;
  // SIGINT/SIGTERM print one line; with --out, the output set's handler (output_run.hpp) replaces
  // this one: it also removes this run's unfinished outputs.
  std::signal(SIGINT, on_interrupt);
  std::signal(SIGTERM, on_interrupt);
  // The --out set's lock and the memory budget (output_run.hpp): checked before any work.
  std::optional<sim::OutputLock> out_lock;
  fs::path out_path;
  if (app.count("--out")) {
    out_path = sim::output_folder(o.out_dir);
    out_lock.emplace(out_path, "lts-design");
    apps::install_interrupt_cleanup("lts-design");
  }
  const std::size_t memory_budget = o.max_memory.empty() ? 0 : sim::parse_memory_size(o.max_memory);  // 0: none
  std::optional<tbb::global_control> limit;
  if (o.threads > 0) limit.emplace(tbb::global_control::max_allowed_parallelism, o.threads);
  // Outputs that cannot be written are refused before the search, not after it.
  check_writable("--json", o.json_path, false);
  check_writable("--out", o.out_dir, true);
  check_writable("--pareto", o.pareto_path, false);
  check_writable("--report", o.report_path, false);
  if (!o.pareto_path.empty()) check_writable("--pareto", fs::path(o.pareto_path).replace_extension(".csv"), false);

  const catalog::Catalog devices =
      o.catalog_dir.empty() ? catalog::Catalog::builtin() : catalog::Catalog::load_dir(o.catalog_dir);
  if (!o.list_groups && !(o.pz > 0)) {
    std::fprintf(stderr, "lts-design: --pz: give the height resolution to reach, a length > 0 in mm (see --help)\n");
    return 2;
  }
  const bool bar = !o.quiet && isatty(STDERR_FILENO);
  const optimize::DesignRequest q = build_request(o, memory_budget, bar, devices);
  const LoadedPart lp = load_design_part(o);
  if (o.list_groups) {
    std::fputs(sim::list_groups(lp.part).c_str(), stdout);
    return 0;
  }
  print_part(o, lp);

  const optimize::DesignReport r = optimize::run_design(lp.part, devices, q);
  if (bar) std::fprintf(stderr, "\r\033[K");

  print_header(o, q, r);
  print_table(r, devices, q);
  nlohmann::json j = design_document(o, q, r, devices, lp);
  const std::string chosen_label = !r.ranked.empty() ? r.ranked.front().pair.label() : "";
  if (!o.pareto_path.empty()) {
    fs::path svg(o.pareto_path), csv = fs::path(o.pareto_path).replace_extension(".csv");
    write_file(svg, optimize::pareto_svg(r.pareto, o.pz, chosen_label));
    write_file(csv, optimize::pareto_csv(r.pareto));
  }
  // The candidate --out writes: the winner, or with nothing feasible the nearest miss the
  // message names (exactly that design).
  const optimize::Candidate* chosen = !r.ranked.empty() ? &r.ranked.front() : r.nearest ? &*r.nearest : nullptr;
  const Job job{o, devices, q, lp, r, memory_budget};
  Shown shown;
  if (r.ranked.empty() && (o.out_dir.empty() || !chosen)) {
    write_report(job, j, chosen, shown);
    std::fprintf(stderr, "lts-design: %s\n", r.no_feasible_message.c_str());
    return 3;
  }

  if (!out_path.empty()) write_out(job, out_path, *chosen, shown);
  write_report(job, j, chosen, shown);
  if (r.ranked.empty()) {
    std::fprintf(stderr, "lts-design: %s\n", r.no_feasible_message.c_str());
    return 3;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return lts::apps::guarded_main(argc, argv, "lts-design", run, "error: "); }
