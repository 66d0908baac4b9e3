// lts-calc: the closed-form design calculator (paper section 4.2, eqs. 12-21; DESIGN.md
// "Calculator"). Reads the knowns from the command line, prints the derived design as an aligned
// table or (--json) one JSON object. Bad input: exit status 2 and one line on stderr.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <optional>
#include <string>
#include <tuple>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "lts/calc/design.hpp"
#include "lts/calc/sensor.hpp"
#include "lts/calc/stripe_noise.hpp"
#include "lts/catalog/catalog.hpp"
#include "cli.hpp"

namespace {

constexpr int kExitUsage = 2;

// A bad-input error for the program: the message is printed as one line.
struct UsageError {
  std::string message;
};

using lts::apps::one_line;

// The solver's input names and the options that set them.
std::string flag_for(const std::string& input) {
  static const std::vector<std::pair<std::string, std::string>> map = {
      {"hres", "--hres"},         {"vres", "--vres"},
      {"pixel_um", "--pixel-um"}, {"sensor_w_mm", "--sensor-mm"},
      {"sensor_h_mm", "--sensor-mm"}, {"sensor_w_mm/sensor_h_mm", "--sensor-mm"},
      {"sensor", "--camera/--pixel-um/--sensor-mm/--format"},
      {"optical_format", "--format"}, {"format", "--format"},
      {"aspect", "--aspect"},     {"f_mm", "--f"},
      {"d_mm", "--d"},            {"fov_x_mm", "--fov-x"},
      {"d_mm/fov_x_mm", "--d/--fov-x"}, {"d_mm/pz_mm/beta_deg", "--d/--pz/--beta"},
      {"beta_deg", "--beta"},     {"pz_mm", "--pz"},
      {"model", "--model"},       {"z_range_mm", "--z-range"},
      {"py_mm", "--py"},          {"fps_hz", "--fps"},
      {"camera", "--camera"},
      {"line_pitch", "--camera"},  {"laser_power_mw", "--laser"},
      {"fan_deg", "--laser"},      {"laser_distance_mm", "--laser-distance"},
      {"line_width_mm", "--line-width-mm/--laser"}, {"wavelength_nm", "--wavelength-nm/--laser"},
      {"reflectance", "--reflectance"}, {"transmission", "--transmission"},
      {"f_number", "--f-number"},  {"magnification", "--d"},
      {"quantum_efficiency", "--camera"},
      {"full_well_e", "--camera"}, {"well_fill", "--well-fill"},
      {"speckle_contrast", "--speckle-contrast"}, {"snr", "--snr"},
      {"coc_um", "--coc-um"},
  };
  for (const auto& [k, v] : map)
    if (k == input) return v;
  return input;
}

std::string g(double v) { return fmt::format("{:.6g}", v); }

struct Row {
  std::string name, value, unit, source;
};

void print_table(const std::vector<Row>& rows) {
  size_t wn = 0, wv = 0, wu = 0;
  for (const auto& r : rows) {
    wn = std::max(wn, r.name.size());
    wv = std::max(wv, r.value.size());
    wu = std::max(wu, r.unit.size());
  }
  for (const auto& r : rows) {
    // Numbers right-aligned (decimal places line up better), words left-aligned.
    const bool numeric = !r.value.empty() && (std::isdigit(static_cast<unsigned char>(r.value[0])) ||
                                              r.value[0] == '-' || r.value[0] == '.');
    std::string line = numeric ? fmt::format("{:<{}}  {:>{}}  {:<{}}", r.name, wn, r.value, wv, r.unit, wu)
                               : fmt::format("{:<{}}  {:<{}}  {:<{}}", r.name, wn, r.value, wv, r.unit, wu);
    if (!r.source.empty()) line += "  " + r.source;
    while (!line.empty() && line.back() == ' ') line.pop_back();
    std::cout << line << '\n';
  }
}

// An aligned table of strings with a header row.
void print_grid(const std::vector<std::vector<std::string>>& grid) {
  if (grid.empty()) return;
  std::vector<size_t> w(grid[0].size(), 0);
  for (const auto& row : grid)
    for (size_t i = 0; i < row.size(); ++i) w[i] = std::max(w[i], row[i].size());
  for (const auto& row : grid) {
    std::string line;
    for (size_t i = 0; i < row.size(); ++i) line += fmt::format("{:<{}}", row[i], i + 1 < row.size() ? w[i] + 2 : 0);
    while (!line.empty() && line.back() == ' ') line.pop_back();
    std::cout << line << '\n';
  }
}

std::string opt_num(const std::optional<double>& v) { return v ? g(*v) : "-"; }

int list_catalog(const lts::catalog::Catalog& cat, const std::string& what, bool json) {
  using namespace lts::catalog;
  std::vector<std::vector<std::string>> grid;
  nlohmann::ordered_json arr = nlohmann::ordered_json::array();
  if (what == "cameras") {
    grid.push_back({"id", "vendor", "model", "hres", "vres", "pixel_um", "fps_full_hz", "tech", "shutter", "mount"});
    for (const Camera& c : cat.cameras()) {
      const std::string tech = c.tech == SensorTech::cmos ? "cmos" : "ccd";
      const std::string sh = c.shutter == Shutter::global ? "global" : "rolling";
      grid.push_back({c.id, c.vendor, c.model, std::to_string(c.hres), std::to_string(c.vres), g(c.pixel_um),
                      g(c.fps_full_hz), tech, sh, c.mount});
      arr.push_back({{"id", c.id}, {"vendor", c.vendor}, {"model", c.model}, {"hres", c.hres}, {"vres", c.vres},
                     {"pixel_um", c.pixel_um}, {"fps_full_hz", c.fps_full_hz}, {"tech", tech}, {"shutter", sh},
                     {"mount", c.mount}});
    }
  } else if (what == "lenses") {
    grid.push_back({"id", "vendor", "model", "f_mm", "mount", "image_circle_mm", "f_number", "mod_mm", "distortion_pct"});
    for (const Lens& l : cat.lenses()) {
      grid.push_back({l.id, l.vendor, l.model, g(l.f_mm), l.mount, g(l.image_circle_mm),
                      g(l.f_number_min) + "-" + g(l.f_number_max), g(l.mod_mm), opt_num(l.distortion_pct)});
      arr.push_back({{"id", l.id}, {"vendor", l.vendor}, {"model", l.model}, {"f_mm", l.f_mm}, {"mount", l.mount},
                     {"image_circle_mm", l.image_circle_mm}, {"f_number_min", l.f_number_min},
                     {"f_number_max", l.f_number_max}, {"mod_mm", l.mod_mm}});
    }
  } else if (what == "lasers") {
    grid.push_back({"id", "vendor", "model", "wavelength_nm", "fan_deg", "power_mw", "line_width_mm", "working_distance_mm"});
    for (const Laser& l : cat.lasers()) {
      grid.push_back({l.id, l.vendor, l.model, g(l.wavelength_nm), g(l.fan_deg), g(l.power_mw), g(l.line_width_mm),
                      g(l.working_distance_mm)});
      arr.push_back({{"id", l.id}, {"vendor", l.vendor}, {"model", l.model}, {"wavelength_nm", l.wavelength_nm},
                     {"fan_deg", l.fan_deg}, {"power_mw", l.power_mw}, {"line_width_mm", l.line_width_mm},
                     {"working_distance_mm", l.working_distance_mm}});
    }
  } else {  // axes
    grid.push_back({"id", "vendor", "model", "kind", "max_speed", "max_accel", "repeatability", "travel"});
    for (const Axis& a : cat.axes()) {
      const bool rot = a.kind == AxisKind::rotary;
      const char* kind = a.kind == AxisKind::linear     ? "linear"
                         : a.kind == AxisKind::conveyor ? "conveyor"
                         : rot                          ? "rotary"
                                                        : "robot";
      const std::string u = rot ? " deg" : " mm";
      grid.push_back({a.id, a.vendor, a.model, kind, g(a.max_speed) + u + "/s", g(a.max_accel) + u + "/s^2",
                      g(a.repeatability) + u, a.travel > 0 ? g(a.travel) + u : "unlimited"});
      arr.push_back({{"id", a.id}, {"vendor", a.vendor}, {"model", a.model}, {"kind", kind},
                     {"max_speed", a.max_speed}, {"max_accel", a.max_accel}, {"repeatability", a.repeatability},
                     {"travel", a.travel}});
    }
  }
  if (json)
    std::cout << arr.dump(2) << '\n';
  else
    print_grid(grid);
  return 0;
}

// --camera ID --roi-rows N: the camera's frame rate at an N-row ROI and what bounds it
// (DESIGN.md "Catalogue conventions").
int camera_timing(const lts::catalog::Camera& cam, int rows, const CLI::App& app, bool json) {
  for (const char* opt : {"--lens", "--f", "--d", "--fov-x", "--beta", "--pz", "--z-range", "--py", "--fps"})
    if (app.count(opt) > 0)
      throw UsageError{std::string("--roi-rows and ") + opt +
                       " conflict: --roi-rows asks for the camera's timing alone; for a design give --z-range "
                       "(it sets the ROI rows)"};
  if (rows < 1 || rows > cam.vres)
    throw UsageError{fmt::format("--roi-rows: {} is outside [1, {}] (the rows of {})", rows, cam.vres, cam.id)};
  const double free_run = cam.free_run_rate_hz(rows);
  const double max_fps = cam.max_frame_rate_hz(rows);
  const std::string timing = !cam.roi_fps.empty() ? (cam.timing_from_datasheet ? "formula+table" : "table")
                             : cam.timing_from_datasheet ? "formula"
                                                         : "derived from fps_full_hz";
  if (json) {
    nlohmann::ordered_json j;
    j["camera"] = cam.id;
    j["kind"] = std::string(lts::catalog::to_string(cam.kind));
    j["roi_rows"] = rows;
    j["max_fps"] = max_fps;
    j["free_run_fps"] = free_run;
    j["timing"] = timing;
    j["frame_overhead_us"] = cam.frame_overhead_us;
    j["row_time_us"] = cam.row_time_us;
    j["trigger_fraction"] = cam.trigger_fraction;
    if (cam.fps_full_link_default_hz) j["fps_full_link_default_hz"] = *cam.fps_full_link_default_hz;
    j["source"] = cam.source;
    if (cam.unverified) j["unverified"] = true;
    else j["checked"] = cam.checked;
    std::cout << j.dump(2) << '\n';
    return 0;
  }
  print_table({{"camera", cam.id, "", cam.vendor + " " + cam.model},
               {"roi_rows", std::to_string(rows), "rows", ""},
               {"free_run_fps", g(free_run), "Hz", timing},
               {"max_fps", g(max_fps), "Hz", "free run, default link limit, x trigger_fraction " + g(cam.trigger_fraction)},
               {"source", cam.unverified ? "unverified" : cam.checked, "", cam.source}});
  return 0;
}

std::string lens_model_name(lts::calc::LensModel m) {
  return m == lts::calc::LensModel::thin_lens ? "thin-lens" : "pinhole";
}
lts::calc::LensModel other_lens(lts::calc::LensModel m) {
  return m == lts::calc::LensModel::thin_lens ? lts::calc::LensModel::pinhole : lts::calc::LensModel::thin_lens;
}

// The quantities the other lens model (pinhole vs focused thin lens, the same Z model) gives more
// than 1 % apart from this result's; empty when it cannot solve these knowns.
struct Differs {
  std::string key;
  double other;
};
std::vector<Differs> other_lens_model_differs(lts::calc::DesignKnowns k, const lts::calc::DesignResult& r) {
  k.lens = other_lens(k.lens);
  lts::calc::DesignResult o;
  try {
    o = lts::calc::solve(k);
  } catch (const lts::calc::DesignError&) {
    return {};
  }
  std::vector<Differs> out;
  const std::vector<std::tuple<std::string, double, double>> pairs = {
      {"f_mm", r.f_mm, o.f_mm},         {"d_mm", r.d_mm, o.d_mm},         {"b_mm", r.b_mm, o.b_mm},
      {"beta_deg", r.beta_deg, o.beta_deg}, {"cov_x_mm", r.cov_x_mm, o.cov_x_mm}, {"ps_x_mm", r.ps_x_mm, o.ps_x_mm},
      {"cov_v_mm", r.cov_v_mm, o.cov_v_mm}, {"ps_z_mm", r.ps_z_mm, o.ps_z_mm}, {"cov_z_mm", r.cov_z_mm, o.cov_z_mm}};
  for (const auto& [key, a, b] : pairs)
    if (std::abs(a - b) > 0.01 * std::max(std::abs(a), std::abs(b))) out.push_back({key, b});
  return out;
}

// The command line, as given.
struct Options {
  std::optional<std::string> camera_id, lens_id, laser_id, format, aspect, catalog_dir, list;
  std::optional<int> hres, vres, roi_rows;
  std::optional<double> pixel_um, f_mm, d_mm, fov_x_mm, beta_deg, pz_mm, z_range_mm, py_mm, fps_hz;
  // The sensor, light and stripe-noise options (DESIGN.md "Colour sensors", "Light budget",
  // "Stripe noise from physics").
  std::optional<double> wavelength_nm, f_number, coc_um, laser_distance_mm, line_width_mm, snr;
  double reflectance = lts::calc::kDefaultReflectance, transmission = lts::calc::kDefaultLensTransmission;
  double well_fill = lts::calc::kDefaultWellFill;
  double speckle_contrast = 1.0;
  std::string peak = "cog";
  std::vector<double> sensor_mm;
  std::string model = "triangulation";
  bool json = false;
};

void define_options(CLI::App& app, Options& o) {
  app.add_option("--camera", o.camera_id, "catalogue camera ID (gives hres, vres, pixel pitch, frame timing)");
  app.add_option("--hres", o.hres, "horizontal resolution, pixels");
  app.add_option("--vres", o.vres, "vertical resolution, pixels");
  app.add_option("--pixel-um", o.pixel_um, "square pixel pitch, um");
  app.add_option("--sensor-mm", o.sensor_mm, "sensor width and height, mm")->expected(2);
  app.add_option("--format", o.format, "optical format, e.g. 2/3 (conventional sizes: 2/3\" = 8.8 x 6.6 mm)");
  app.add_option("--aspect", o.aspect, "aspect for --format, e.g. 4:3 (default), 16:9");
  app.add_option("--lens", o.lens_id, "catalogue lens ID (gives f)");
  app.add_option("--f", o.f_mm, "focal length, mm");
  app.add_option("--d", o.d_mm, "standoff: camera centre to working point, mm");
  app.add_option("--fov-x", o.fov_x_mm, "field of view along the laser line, mm (eq. 13)");
  app.add_option("--beta", o.beta_deg, "tilt: optical axis to laser plane, deg (0 < beta <= 90)");
  app.add_option("--pz", o.pz_mm, "required height step per pixel, mm (gives beta)");
  app.add_option("--model", o.model,
                 "triangulation (default: the focused thin lens, ps_z = PS_V / sin beta) or paper (the paper's "
                 "printed formulas: a pinhole of principal distance f, eqs. 19-21)")
      ->check(CLI::IsMember({"triangulation", "paper"}));
  app.add_option("--f-number", o.f_number,
                 "F-number N, one for the depth of field, the exposure and the speckle (default 8, clamped to --lens' "
                 "range; within that range)");
  app.add_option("--coc-um", o.coc_um, "circle of confusion on the sensor, um (default one pixel, the smaller pitch)");
  app.add_option("--z-range", o.z_range_mm, "height range to measure, mm (gives the ROI rows)");
  app.add_option("--py", o.py_mm, "profile spacing along the scan, mm (gives the speed)");
  app.add_option("--roi-rows", o.roi_rows,
                 "with --camera alone: the camera's frame rate at an ROI of this many rows (its timing model, "
                 "measured table, default link limit and trigger limit)");
  app.add_option("--fps", o.fps_hz, "frame rate to use, Hz (default: the camera's maximum at the ROI)");
  app.add_option("--laser", o.laser_id,
                 "catalogue laser ID (wavelength for a colour camera's channel and the speckle; power, fan and line "
                 "width for the exposure and the peak detector)");
  app.add_option("--wavelength-nm", o.wavelength_nm,
                 "laser wavelength, nm, without --laser (picks a colour camera's channel, gives the speckle sigma_z; "
                 "default 660)");
  app.add_option("--laser-distance", o.laser_distance_mm,
                 "laser exit to the surface, mm, for the exposure (default: the laser's working distance)");
  app.add_option("--reflectance", o.reflectance, "diffuse reflectance of the part, 0..1 (default 0.5)");
  app.add_option("--transmission", o.transmission, "lens transmission, 0..1 (default 0.9)");
  app.add_option("--well-fill", o.well_fill, "fraction of the full well the line's peak fills (default 0.5)");
  // The stripe's noise from physics (DESIGN.md "Stripe noise from physics").
  lts::apps::add_speckle_contrast_option(app, o.speckle_contrast);
  app.add_option("--line-width-mm", o.line_width_mm, "laser line width, 1/e^2 full width, mm (default: the laser's)");
  app.add_option("--snr", o.snr, "the line peak's signal-to-noise ratio (default: the light budget, half the full well)");
  app.add_option("--peak", o.peak, "peak detector: cog (default), gauss or zero")->check(CLI::IsMember({"cog", "gauss", "zero"}));
  app.add_flag("--json", o.json, "print one JSON object");
  app.add_option("--catalog", o.catalog_dir, "catalogue directory (cameras.toml, lenses.toml, lasers.toml, axes.toml)");
  app.add_option("--list", o.list, "list the catalogue: cameras, lenses, lasers or axes")
      ->check(CLI::IsMember({"cameras", "lenses", "lasers", "axes"}));
}

// The catalogue, loaded only when something needs it.
struct LazyCatalog {
  const std::optional<std::string>& catalog_dir;
  std::optional<lts::catalog::Catalog> loaded;
  const lts::catalog::Catalog& operator()() {
    if (catalog_dir) {
      if (!loaded) loaded = lts::catalog::Catalog::load_dir(*catalog_dir);
      return *loaded;
    }
    return lts::catalog::Catalog::builtin();
  }
};

// The design as the stages build it: the knowns and the devices, the solved result, the light
// budget, the skew and blur, the stripe noise.
struct Design {
  lts::calc::DesignKnowns k;
  const lts::catalog::Camera* cam = nullptr;
  const lts::catalog::Lens* lens = nullptr;
  const lts::catalog::Laser* laser = nullptr;
  double lambda_nm = 0;  // the laser's wavelength, nm (given, the laser's or the default)
  bool bayer = false;    // a colour camera
  lts::calc::DesignResult r;
  std::vector<Differs> differs;  // the other lens model's figures where they differ
  std::optional<lts::calc::LightBudget> light;
  std::optional<lts::calc::FpsBound> fps_bound;
  double n_used = 0;
  std::optional<double> skew_mm, blur_mm;
  lts::calc::WorkingPointNoiseInputs ni;
  lts::calc::WorkingPointNoise nz;
  std::string snr_source;
  bool any_noise = false;
  std::string lens_note;  // why the lens does not fit the camera; empty when it does
};

// The Z model, and the sensor from --camera or from its size options.
void sensor_knowns(const Options& o, const CLI::App& app, LazyCatalog& catalog, Design& s) {
  s.k.model = lts::calc::parse_z_model(o.model);
  // --model paper keeps the paper's printed formulas whole: its pinhole too (DESIGN.md "Optics").
  s.k.lens = s.k.model == lts::calc::ZModel::paper ? lts::calc::LensModel::pinhole : lts::calc::LensModel::thin_lens;
  if (o.camera_id) {
    for (const char* opt : {"--hres", "--vres", "--pixel-um", "--sensor-mm", "--format", "--aspect"})
      if (app.count(opt) > 0)
        throw UsageError{std::string("--camera and ") + opt +
                         " conflict: the camera gives the sensor; drop " + opt + " or --camera"};
    try {
      s.cam = &catalog().camera(*o.camera_id);
    } catch (const lts::catalog::UnknownIdError& e) {
      throw UsageError{std::string("--camera: ") + e.what()};
    }
    s.k.hres = s.cam->hres;
    s.k.vres = s.cam->vres;
    s.k.pixel_um = s.cam->pixel_um;
    s.k.max_fps_at_rows = [cam = s.cam](int rows) { return cam->max_frame_rate_hz(rows); };
  } else {
    s.k.hres = o.hres;
    s.k.vres = o.vres;
    s.k.pixel_um = o.pixel_um;
    if (!o.sensor_mm.empty()) {
      s.k.sensor_w_mm = o.sensor_mm.at(0);
      s.k.sensor_h_mm = o.sensor_mm.at(1);
    }
    s.k.optical_format = o.format;
    s.k.aspect = o.aspect;
    const int n_size = int(o.pixel_um.has_value()) + int(!o.sensor_mm.empty()) + int(o.format.has_value());
    if (!o.hres || !o.vres)
      throw UsageError{"--hres and --vres are required without --camera (e.g. --hres 1280 --vres 1024), or give --camera ID"};
    if (n_size == 0)
      throw UsageError{"the sensor size is missing: give one of --pixel-um P, --sensor-mm W H, --format 2/3 [--aspect 4:3], or --camera ID"};
    if (n_size > 1)
      throw UsageError{"--pixel-um, --sensor-mm and --format conflict: give only one of them"};
  }
}

// The lens (--lens or --f), and the missing geometry knowns named in the options' words.
void lens_knowns(const Options& o, LazyCatalog& catalog, Design& s) {
  if (o.lens_id) {
    if (o.f_mm) throw UsageError{"--lens and --f conflict: the lens gives f; drop --f or --lens"};
    try {
      s.lens = &catalog().lens(*o.lens_id);
    } catch (const lts::catalog::UnknownIdError& e) {
      throw UsageError{std::string("--lens: ") + e.what()};
    }
    s.k.f_mm = s.lens->f_mm;
    s.k.mod_mm = s.lens->mod_mm;
    s.k.f_number_min = s.lens->f_number_min;
    s.k.f_number_max = s.lens->f_number_max;
    s.k.f_number = o.f_number.value_or(std::clamp(lts::calc::kDefaultFNumber, s.lens->f_number_min, s.lens->f_number_max));
  } else {
    s.k.f_mm = o.f_mm;
  }
  // Missing knowns, in the options' words; consistency of redundant knowns is the solver's job.
  const int n_geo = int(s.k.f_mm.has_value()) + int(o.d_mm.has_value()) + int(o.fov_x_mm.has_value());
  const bool tilt_pair = o.beta_deg && o.pz_mm;
  if (n_geo < 2 && !(n_geo == 1 && tilt_pair && !o.fov_x_mm)) {
    if (!s.k.f_mm && !(o.d_mm && o.fov_x_mm))
      throw UsageError{"the focal length is missing: give --f MM or --lens ID (or both --d and --fov-x)"};
    throw UsageError{"the standoff is missing: give --d MM or --fov-x MM"};
  }
  if (!o.beta_deg && !o.pz_mm)
    throw UsageError{"the tilt is missing: give --beta DEG (0 < beta <= 90) or --pz MM"};
  s.k.d_mm = o.d_mm;
  s.k.fov_x_mm = o.fov_x_mm;
  s.k.beta_deg = o.beta_deg;
  s.k.pz_mm = o.pz_mm;
  s.k.z_range_mm = o.z_range_mm;
  s.k.py_mm = o.py_mm;
  s.k.fps_hz = o.fps_hz;
  if (!s.k.f_number) s.k.f_number = o.f_number;
  s.k.coc_um = o.coc_um;
}

// The laser: its wavelength picks a colour camera's channel (DESIGN.md "Colour sensors").
void laser_knowns(const Options& o, LazyCatalog& catalog, Design& s) {
  if (o.laser_id) {
    if (o.wavelength_nm) throw UsageError{"--laser and --wavelength-nm conflict: the laser gives the wavelength"};
    try {
      s.laser = &catalog().laser(*o.laser_id);
    } catch (const lts::catalog::UnknownIdError& e) {
      throw UsageError{std::string("--laser: ") + e.what()};
    }
  }
  if (o.wavelength_nm && !(*o.wavelength_nm > 0 && std::isfinite(*o.wavelength_nm)))
    throw UsageError{"--wavelength-nm must be a positive number"};
  s.lambda_nm = s.laser ? s.laser->wavelength_nm : o.wavelength_nm.value_or(lts::calc::kDefaultLaserWavelengthNm);
  s.bayer = s.cam && s.cam->colour != lts::catalog::Colour::mono;
  const lts::calc::LinePitch pitch = lts::calc::line_pitch(s.bayer, s.lambda_nm);
  s.k.line_pitch_u_px = pitch.u_px;
  s.k.line_pitch_v_px = pitch.v_px;
}

// The solved design, and where the other lens model differs from it.
void solve_design(Design& s) {
  lts::calc::DesignResult& r = s.r;
  try {
    r = lts::calc::solve(s.k);
  } catch (const lts::calc::DesignError& e) {
    throw UsageError{flag_for(e.input()) + ": " + e.what()};
  }
  s.differs = other_lens_model_differs(s.k, r);
}

// Exposure (DESIGN.md "Light budget"), with a laser: the exposure that fills well_fill of the
// full well at the line's peak; the frame rate is then bounded by the readout and the exposure.
void exposure(const Options& o, const CLI::App& app, Design& s) {
  lts::calc::DesignResult& r = s.r;
  if (!s.laser)
    for (const char* opt : {"--laser-distance", "--reflectance", "--transmission", "--well-fill"})
      if (app.count(opt) > 0) throw UsageError{std::string(opt) + " needs --laser ID (the exposure needs the laser)"};
  if (s.laser) {
    s.n_used = r.f_number;  // the design's one F-number (DESIGN.md "Optics")
    if (!(r.d_mm > r.f_mm)) throw UsageError{"--d: the exposure needs the standoff beyond the focal length"};
    lts::calc::LightBudgetInput in;
    in.laser_power_mw = s.laser->power_mw;
    in.fan_deg = s.laser->fan_deg;
    in.laser_distance_mm = o.laser_distance_mm.value_or(s.laser->working_distance_mm);
    in.line_width_mm = s.laser->line_width_at_mm(in.laser_distance_mm);
    in.wavelength_nm = s.laser->wavelength_nm;
    in.reflectance = o.reflectance;
    in.transmission = o.transmission;
    in.f_number = s.n_used;
    in.magnification = r.f_mm / (r.d_mm - r.f_mm);  // thin lens focused at d
    in.pixel_um = r.pixel_v_um;
    if (s.cam) {
      in.quantum_efficiency = s.cam->quantum_efficiency_at(s.laser->wavelength_nm).value_or(lts::calc::kDefaultQuantumEfficiency);
      in.full_well_e = s.cam->full_well_e.value_or(lts::calc::kDefaultFullWellE);
    }
    in.well_fill = o.well_fill;
    try {
      s.light = lts::calc::light_budget(in);
    } catch (const lts::calc::DesignError& e) {
      throw UsageError{flag_for(e.input()) + ": " + e.what()};
    }
    if (r.max_fps) {
      const lts::calc::FrameRate fr = lts::calc::frame_rate_with_exposure(*r.max_fps, s.light->exposure_us);
      s.fps_bound = fr.bound;
      if (o.fps_hz && *o.fps_hz > 1e6 / s.light->exposure_us * (1 + 1e-9))
        throw UsageError{fmt::format("--fps: {} Hz leaves less than the exposure {:.4g} us a frame; use --fps <= {:.6g}",
                                     *o.fps_hz, s.light->exposure_us, 1e6 / s.light->exposure_us)};
      if (!o.fps_hz && fr.bound == lts::calc::FpsBound::exposure) {
        s.k.fps_hz = fr.fps_hz;  // the exposure sets the rate, and with it the speed
        r = lts::calc::solve(s.k);
      }
    }
  }
}

// Rolling shutter (DESIGN.md "Rolling shutter"): the frame's skew along the scan, the motion blur,
// and the stripe noise at the working point.
void skew_and_noise(const Options& o, Design& s) {
  const lts::calc::DesignResult& r = s.r;
  if (s.cam && r.speed_mm_s)
    s.skew_mm = s.cam->shutter == lts::catalog::Shutter::rolling
                  ? lts::calc::rolling_skew_mm(*r.speed_mm_s, s.cam->row_time_us, r.roi_rows.value_or(r.vres))
                  : 0.0;
  if (s.light && r.speed_mm_s) s.blur_mm = lts::calc::motion_blur_mm(*r.speed_mm_s, s.light->exposure_us);
  // Stripe noise: speckle from lambda and N, the peak detector from the line width and the SNR.
  s.ni.f_mm = r.f_mm;
  s.ni.d_mm = r.d_mm;
  s.ni.beta_deg = r.beta_deg;
  s.ni.ps_v_mm = r.ps_v_mm;
  s.ni.ps_z_mm = r.ps_z_mm;
  s.ni.wavelength_nm = o.wavelength_nm ? o.wavelength_nm : s.laser ? std::optional<double>(s.laser->wavelength_nm) : std::nullopt;
  // The design's one F-number (DESIGN.md "Optics": given, else 8 within the lens' range).
  s.ni.f_number = r.f_number;
  // The pixels ps_v is the footprint of (a colour sensor's channel): the line's diffraction blur in them.
  s.ni.pixel_um = r.pixel_v_um * r.line_pitch_v_px;
  s.ni.speckle_contrast = o.speckle_contrast;
  s.ni.line_width_mm = o.line_width_mm ? o.line_width_mm : s.laser ? std::optional<double>(s.laser->line_width_mm) : std::nullopt;
  s.ni.detector = lts::calc::parse_peak_detector(o.peak);
  lts::calc::WellFillBudget budget;
  if (s.cam && s.cam->full_well_e) budget.full_well_e = *s.cam->full_well_e;
  if (s.cam && s.cam->read_noise_e) budget.read_noise_e = *s.cam->read_noise_e;
  s.snr_source = "given";
  try {
    if (!std::isfinite(o.speckle_contrast) || o.speckle_contrast < 0 || o.speckle_contrast > 1)
      throw UsageError{"--speckle-contrast: must be in [0, 1] (1: fully developed speckle)"};
    if (o.snr && !(std::isfinite(*o.snr) && *o.snr > 0)) throw UsageError{"--snr: must be a finite positive number"};
    if (o.wavelength_nm && !(std::isfinite(*o.wavelength_nm) && *o.wavelength_nm > 0))
      throw UsageError{"--wavelength-nm: must be a finite positive number (e.g. 660)"};
    if (o.f_number && !(std::isfinite(*o.f_number) && *o.f_number > 0))
      throw UsageError{"--f-number: must be a finite positive number (e.g. 8)"};
    if (o.line_width_mm && !(std::isfinite(*o.line_width_mm) && *o.line_width_mm > 0))
      throw UsageError{"--line-width-mm: must be a finite positive number (e.g. 0.1)"};
    if (o.snr) {
      s.ni.snr = *o.snr;
    } else {
      // the budget's shot and read noise (calc::PeakNoise); a given --snr is white noise at it
      const lts::calc::PeakNoise pn = lts::calc::peak_noise_from_light_budget(budget);
      s.ni.snr = pn.snr;
      s.ni.shot_fraction = pn.shot_fraction;
      s.snr_source = fmt::format("light budget: {} of {} e- well, {} e- read noise{}", g(budget.fill),
                               g(budget.full_well_e), g(budget.read_noise_e),
                               s.cam && s.cam->full_well_e && s.cam->read_noise_e ? "" : " (defaults)");
    }
  } catch (const std::invalid_argument& e) {
    throw UsageError{e.what()};
  }
  try {
    s.nz = lts::calc::working_point_noise(s.ni);
  } catch (const std::invalid_argument& e) {
    throw UsageError{std::string("stripe noise: ") + e.what()};
  }
  s.any_noise = s.nz.speckle_sigma_z_mm || s.nz.peak_sigma_z_mm;
}

// --json: the design as one JSON object.
void print_json(const Design& s) {
  const lts::calc::DesignResult& r = s.r;
  nlohmann::ordered_json j;
  j["model"] = std::string(lts::calc::to_string(r.model));
  if (s.cam) j["camera"] = s.cam->id;
  if (s.lens) j["lens"] = s.lens->id;
  j["hres"] = r.hres;
  j["vres"] = r.vres;
  j["pixel_h_um"] = r.pixel_h_um;
  j["pixel_v_um"] = r.pixel_v_um;
  j["sensor_w_mm"] = r.sensor_w_mm;
  j["sensor_h_mm"] = r.sensor_h_mm;
  j["f_mm"] = r.f_mm;
  j["alpha_h_deg"] = r.alpha_h_deg;
  j["alpha_v_deg"] = r.alpha_v_deg;
  j["d_mm"] = r.d_mm;
  j["lens_model"] = lens_model_name(r.lens);
  j["b_mm"] = r.b_mm;
  j["magnification"] = r.magnification;
  j["beta_deg"] = r.beta_deg;
  j["cov_x_mm"] = r.cov_x_mm;
  j["ps_x_mm"] = r.ps_x_mm;
  j["cov_v_mm"] = r.cov_v_mm;
  j["ps_v_mm"] = r.ps_v_mm;
  j["cov_y_mm"] = r.cov_y_mm;
  j["footprint_y_mm"] = r.footprint_y_mm;
  j["cov_z_mm"] = r.cov_z_mm;
  j["ps_z_mm"] = r.ps_z_mm;
  j["z_range_mm"] = r.z_range_mm;
  j["f_number"] = r.f_number;
  j["coc_um"] = r.coc_um;
  j["dof_near_mm"] = r.dof_near_mm;
  j["dof_far_mm"] = r.dof_far_mm ? nlohmann::ordered_json(*r.dof_far_mm) : nlohmann::ordered_json(nullptr);
  j["scheimpflug_deg"] = r.scheimpflug_deg;
  if (!s.differs.empty()) {
    nlohmann::ordered_json o;
    o["lens_model"] = lens_model_name(other_lens(r.lens));
    for (const Differs& x : s.differs) o[x.key] = x.other;
    j["other_lens_model"] = o;
  }
  if (r.z_range_requested_mm) j["z_range_requested_mm"] = *r.z_range_requested_mm;
  if (r.roi_rows) j["roi_rows"] = *r.roi_rows;
  if (r.max_fps) j["max_fps"] = *r.max_fps;
  if (r.fps_hz) j["fps_hz"] = *r.fps_hz;
  if (r.py_mm) j["py_mm"] = *r.py_mm;
  if (r.speed_mm_s) j["speed_mm_s"] = *r.speed_mm_s;
  if (s.bayer) {
    j["colour"] = std::string(lts::catalog::to_string(s.cam->colour));
    j["bayer_channel"] = std::string(lts::calc::to_string(lts::calc::bayer_channel_for_nm(s.lambda_nm)));
    j["line_pitch_px"] = {r.line_pitch_u_px, r.line_pitch_v_px};
  }
  if (s.skew_mm) j["rolling_skew_mm"] = *s.skew_mm;
  if (s.light) {
    j["exposure_us"] = s.light->exposure_us;
    j["exposure_f_number"] = s.n_used;
    j["electrons_per_s"] = s.light->electrons_per_s;
    if (s.fps_bound) j["fps_bound"] = std::string(lts::calc::to_string(*s.fps_bound));
    if (s.blur_mm) {
      j["motion_blur_mm"] = *s.blur_mm;
      j["motion_blur_ok"] = *s.blur_mm <= 0.5 * *r.py_mm;
    }
  }
  if (s.laser) j["laser"] = s.laser->id;
  if (s.nz.speckle_sigma_z_mm) {
    j["wavelength_nm"] = *s.ni.wavelength_nm;
    j["speckle_contrast"] = s.ni.speckle_contrast;
    j["sin_u_obs"] = *s.nz.sin_u_obs;
    j["speckle_sigma_z_mm"] = *s.nz.speckle_sigma_z_mm;
  }
  if (s.nz.peak_sigma_z_mm) {
    j["line_width_mm"] = *s.ni.line_width_mm;
    j["line_width_px"] = *s.nz.line_width_px;
    j["geometric_line_width_px"] = *s.nz.geometric_line_width_px;
    if (s.nz.blur_width_px) j["blur_width_px"] = *s.nz.blur_width_px;
    if (s.nz.blur_working_f_number) j["blur_working_f_number"] = *s.nz.blur_working_f_number;
    j["snr"] = s.ni.snr;
    j["peak_detector"] = std::string(lts::calc::to_string(s.ni.detector));
    j["peak_sigma_v_px"] = *s.nz.peak_sigma_v_px;
    j["peak_sigma_z_mm"] = *s.nz.peak_sigma_z_mm;
  }
  if (s.any_noise) {
    j["pixel_ps_z_mm"] = s.nz.pixel_ps_z_mm;
    j["binding_limit"] = std::string(lts::calc::to_string(s.nz.binding));
  }
  if (s.cam && s.lens) j["lens_compatible"] = s.lens_note.empty();
  if (!s.lens_note.empty()) j["lens_note"] = s.lens_note;
  std::cout << j.dump(2) << '\n';
}

// The design as an aligned table: name, value, unit, source.
void print_rows(const Options& o, const Design& s) {
  const lts::calc::DesignResult& r = s.r;
  const bool tri = r.model == lts::calc::ZModel::triangulation;
  std::vector<Row> rows = {
      {"model", std::string(lts::calc::to_string(r.model)), "", tri ? "(DESIGN.md: ps_z = PS_V / sin beta)" : "(paper eqs. 19-20 as printed, PS = COV/Res)"},
  };
  if (s.cam) rows.push_back({"camera", s.cam->id, "", s.cam->vendor + " " + s.cam->model});
  if (s.lens) rows.push_back({"lens", s.lens->id, "", s.lens->vendor + " " + s.lens->model});
  const std::vector<Row> more = {
      {"hres", std::to_string(r.hres), "px", ""},
      {"vres", std::to_string(r.vres), "px", ""},
      {"pixel_h", g(r.pixel_h_um), "um", ""},
      {"pixel_v", g(r.pixel_v_um), "um", ""},
      {"sensor_w", g(r.sensor_w_mm), "mm", ""},
      {"sensor_h", g(r.sensor_h_mm), "mm", ""},
      {"f", g(r.f_mm), "mm", ""},
      {"alpha_h", g(r.alpha_h_deg), "deg", "eq. 12"},
      {"alpha_v", g(r.alpha_v_deg), "deg", "eq. 12"},
      {"d", g(r.d_mm), "mm", o.fov_x_mm && !o.d_mm ? (tri ? "f (1 + fov_x / sensor_w)" : "eq. 13") : ""},
      {"b", g(r.b_mm), "mm", tri ? "principal distance f d / (d - f), focused at d" : "principal distance f (pinhole)"},
      {"magnification", g(r.magnification), "", tri ? "f / (d - f)" : "f / d"},
      {"beta", g(r.beta_deg), "deg", o.pz_mm ? (tri ? "asin(PS_V / pz)" : "eq. 21") : ""},
      {"cov_x", g(r.cov_x_mm), "mm", "eq. 14"},
      {"ps_x", g(r.ps_x_mm), "mm", "eq. 15, COV_X / HRes"},
      {"cov_v", g(r.cov_v_mm), "mm", "eq. 16"},
      {"ps_v", g(r.ps_v_mm), "mm", "COV_V / VRes"},
      {"cov_y", g(r.cov_y_mm), "mm", "eq. 17"},
      {"foot_y", g(r.footprint_y_mm), "mm", "eq. 18, footprint projection (not py)"},
      {"cov_z", g(r.cov_z_mm), "mm", tri ? "COV_V / sin beta" : "eq. 19"},
      {"ps_z", g(r.ps_z_mm), "mm", tri ? "PS_V / sin beta" : "eq. 20"},
      {"z_range", g(r.z_range_mm), "mm", r.roi_rows ? "roi_rows * ps_z" : "vres * ps_z"},
      {"f_number", g(r.f_number), "", o.f_number ? "given" : (s.lens ? "8 within the lens' range" : "default")},
      {"coc", g(r.coc_um), "um", o.coc_um ? "given" : "one pixel"},
      {"dof_near", g(r.dof_near_mm), "mm", "d f^2 / (f^2 + N c (d - f))"},
      {"dof_far", r.dof_far_mm ? g(*r.dof_far_mm) : "inf", "mm", "d f^2 / (f^2 - N c (d - f))"},
      {"scheimpflug", g(r.scheimpflug_deg), "deg", "atan(m / tan beta): sensor tilt for focus on the laser plane"},
  };
  rows.insert(rows.end(), more.begin(), more.end());
  if (r.z_range_requested_mm) rows.push_back({"z_range_requested", g(*r.z_range_requested_mm), "mm", ""});
  if (r.roi_rows) rows.push_back({"roi_rows", std::to_string(*r.roi_rows), "rows", "ceil(z_range / ps_z)"});
  if (r.max_fps) rows.push_back({"max_fps", g(*r.max_fps), "Hz", fmt::format("camera at {} rows", r.roi_rows.value_or(r.vres))});
  if (r.fps_hz && o.fps_hz) rows.push_back({"fps", g(*r.fps_hz), "Hz", "given"});
  if (r.py_mm) rows.push_back({"py", g(*r.py_mm), "mm", ""});
  if (r.speed_mm_s) rows.push_back({"speed", g(*r.speed_mm_s), "mm/s", "py * fps"});
  if (s.bayer)
    rows.push_back({"line_pitch", fmt::format("{} x {}", r.line_pitch_u_px, r.line_pitch_v_px), "px",
                    fmt::format("{} channel of {} at {:g} nm{}", lts::calc::to_string(lts::calc::bayer_channel_for_nm(s.lambda_nm)),
                                lts::catalog::to_string(s.cam->colour), s.lambda_nm,
                                s.laser || o.wavelength_nm ? "" : " (default)")});
  if (s.skew_mm) rows.push_back({"rolling_skew", g(*s.skew_mm), "mm", "speed * row_time * rows"});
  if (s.light) {
    rows.push_back({"exposure", g(s.light->exposure_us), "us",
                    fmt::format("fills {:g} of the full well at N {:g}", o.well_fill, s.n_used)});
    if (s.fps_bound) rows.push_back({"fps_bound", std::string(lts::calc::to_string(*s.fps_bound)), "", ""});
    if (s.blur_mm)
      rows.push_back({"motion_blur", g(*s.blur_mm), "mm", *s.blur_mm <= 0.5 * *r.py_mm ? "<= py / 2" : "> py / 2 (too much)"});
  }
  if (s.nz.speckle_sigma_z_mm) {
    rows.push_back({"sin_u_obs", g(*s.nz.sin_u_obs), "", fmt::format("(f / N) / 2d, N = {}", g(*s.ni.f_number))});
    rows.push_back({"speckle_sigma_z", g(*s.nz.speckle_sigma_z_mm), "mm",
                    fmt::format("C lambda / (2 pi sin u_obs sin beta), {} nm, C = {}", g(*s.ni.wavelength_nm), g(s.ni.speckle_contrast))});
  }
  if (s.nz.peak_sigma_z_mm) {
    if (s.nz.blur_width_px) {
      rows.push_back({"line_width", g(*s.nz.line_width_px), "px",
                      fmt::format("sqrt(geometric^2 + blur^2): {} mm x cos beta / ps_v = {} px, diffraction {} px "
                                  "(1.68 lambda N_w / pixel, N_w = N (1 + m) = {}{})",
                                  g(*s.ni.line_width_mm), g(*s.nz.geometric_line_width_px), g(*s.nz.blur_width_px),
                                  g(*s.nz.blur_working_f_number),
                                  s.ni.wavelength_nm ? "" : fmt::format(", lambda {} nm assumed", g(lts::calc::kDefaultLaserWavelengthNm)))});
    } else {
      rows.push_back({"line_width", g(*s.nz.line_width_px), "px", fmt::format("{} mm x cos beta / ps_v", g(*s.ni.line_width_mm))});
    }
    rows.push_back({"snr", g(s.ni.snr), "", s.snr_source});
    rows.push_back({"peak_sigma_v", g(*s.nz.peak_sigma_v_px), "px", std::string(lts::calc::to_string(s.ni.detector))});
    rows.push_back({"peak_sigma_z", g(*s.nz.peak_sigma_z_mm), "mm", "peak_sigma_v ps_v / sin beta"});
  }
  if (s.any_noise) rows.push_back({"binding_limit", std::string(lts::calc::to_string(s.nz.binding)), "", "largest of ps_z, peak_sigma_z, speckle_sigma_z"});
  if (!s.lens_note.empty()) rows.push_back({"lens_note", "incompatible", "", s.lens_note});
  if (!s.differs.empty()) {
    std::string what;
    for (const Differs& x : s.differs)
      what += fmt::format("{}{} {}", what.empty() ? "" : ", ", x.key, g(x.other));
    rows.push_back({"differs", lens_model_name(other_lens(r.lens)), "",
                    "by more than 1 %: " + what +
                        (tri ? " (the pinhole of --model paper, this Z model)" : " (the default's focused lens, this Z model)")});
  }
  print_table(rows);
}

// The stages in order: options, catalogue listing, knowns (sensor, lens, laser), solve, exposure,
// skew and stripe noise, then the table or the JSON object.
int run(int argc, char** argv) {
  CLI::App app{"lts-calc: closed-form laser triangulation design (paper eqs. 12-21, DESIGN.md)"};
  Options o;
  define_options(app, o);
  if (const std::optional<int> done = lts::apps::parse_command_line(app, argc, argv, "lts-calc")) return *done;

  LazyCatalog catalog{o.catalog_dir, {}};
  if (o.list) return list_catalog(catalog(), *o.list, o.json);

  Design s;
  sensor_knowns(o, app, catalog, s);
  if (s.cam && o.roi_rows) return camera_timing(*s.cam, *o.roi_rows, app, o.json);
  if (o.roi_rows) throw UsageError{"--roi-rows needs --camera ID (it reports that camera's frame rate at the ROI)"};
  lens_knowns(o, catalog, s);
  laser_knowns(o, catalog, s);
  solve_design(s);
  exposure(o, app, s);
  skew_and_noise(o, s);
  if (s.cam && s.lens) {
    const auto c = lts::catalog::compatible(*s.cam, *s.lens);
    if (!c.ok) s.lens_note = c.reason;
  }

  if (o.json)
    print_json(s);
  else
    print_rows(o, s);
  return 0;
}


}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const UsageError& e) {
    std::cerr << "lts-calc: " << one_line(e.message) << '\n';
  } catch (const lts::catalog::CatalogError& e) {
    std::cerr << "lts-calc: --catalog: " << one_line(e.what()) << '\n';
  } catch (const lts::InputError& e) {  // every other library's bad input (docs/ARCHITECTURE.md "Errors")
    std::cerr << "lts-calc: " << one_line(e.what()) << '\n';
  } catch (const lts::calc::DesignError& e) {
    std::cerr << "lts-calc: " << flag_for(e.input()) << ": " << one_line(e.what()) << '\n';
  } catch (const std::exception& e) {
    std::cerr << "lts-calc: " << one_line(e.what()) << '\n';
  }
  return kExitUsage;
}
