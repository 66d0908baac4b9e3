// scene_to_toml: the inverse of parse_scene for the keys it reads (see scene.hpp), one writer per
// section (scene_sections.hpp), in the order of kSceneSections (scene.cpp).
#include <cmath>
#include <string>

#include <fmt/format.h>

#include "lts/sim/scene.hpp"
#include "scene_sections.hpp"

namespace lts::sim {
namespace {

// Shortest text that reads back to the same double ({} is round-trip exact in fmt).
std::string num(double v) {
  if (v == 0) return "0.0";
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".eE") == std::string::npos && s.find("inf") == std::string::npos &&
      s.find("nan") == std::string::npos)
    s += ".0";
  return s;
}
std::string vec3(const Eigen::Vector3d& v) { return fmt::format("[{}, {}, {}]", num(v.x()), num(v.y()), num(v.z())); }

std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (c == '\n') { out += "\\n"; continue; }
    out += c;
  }
  return out + "\"";
}

template <std::size_t N>
std::string list(const std::array<double, N>& a) {
  std::string s = "[";
  for (std::size_t i = 0; i < N; ++i) s += (i ? ", " : "") + num(a[i]);
  return s + "]";
}

void units(std::string& out, const PartUnits& u) {
  if (!u.units.empty()) out += fmt::format("units = {}\n", quoted(u.units));
  if (!u.up.empty()) out += fmt::format("up = {}\n", quoted(u.up));
  if (u.deflection_mm > 0) out += fmt::format("deflection_mm = {}\n", num(u.deflection_mm));
}

void placement(std::string& out, const Placement& p) {
  if ((p.scale.array() == p.scale.x()).all())
    out += fmt::format("scale = {}\n", num(p.scale.x()));
  else
    out += fmt::format("scale = {}\n", vec3(p.scale));
  out += fmt::format("translate_mm = {}\nrotate_deg = {}\n", vec3(p.translate_mm), vec3(p.rotate_deg));
}

// The keys of one pass; the first pass, written as [motion] keys, has no kind, axis or offset.
void pass_keys(std::string& out, const PassSpec& p, bool first) {
  const bool lin = p.kind == PassKind::linear;
  if (!first) out += fmt::format("kind = {}\n", lin ? "\"linear\"" : "\"rotary\"");
  out += fmt::format("{} = {}\n", lin ? "speed_mm_s" : "speed_deg_s", num(p.speed));
  if (p.accel > 0) out += fmt::format("{} = {}\n", lin ? "accel_mm_s2" : "accel_deg_s2", num(p.accel));
  if (p.start) out += fmt::format("{} = {}\n", lin ? "start_mm" : "start_deg", num(*p.start));
  if (p.end) out += fmt::format("{} = {}\n", lin ? "end_mm" : "end_deg", num(*p.end));
  if (!first) {
    if (!lin) out += fmt::format("axis_point_mm = {}\naxis_dir = {}\n", vec3(p.axis_point_mm), vec3(p.axis_dir));
    if (!p.offset_mm.isZero()) out += fmt::format("offset_mm = {}\n", vec3(p.offset_mm));
  }
}

}  // namespace

namespace detail {

void write_part(std::string& out, const Scene& scene) {
  out += "[part]\n";
  out += fmt::format("mesh = {}\n", quoted(scene.part_mesh.generic_string()));
  units(out, scene.part_units);
  placement(out, scene.part);
}

void write_fixtures(std::string& out, const Scene& scene) {
  for (const auto& f : scene.fixtures) {
    out += fmt::format("\n[[fixture]]\nmesh = {}\n", quoted(f.mesh.generic_string()));
    units(out, f.units);
    placement(out, f.placement);
  }
}

void write_laser(std::string& out, const Scene& scene) {
  const LaserSpec& l = scene.laser;
  out += "\n[[laser]]\n";
  if (!l.catalog_id.empty()) out += fmt::format("laser = {}\n", quoted(l.catalog_id));
  out += fmt::format("origin_mm = {}\nfan_deg = {}\ntilt_deg = {}\nsamples = {}\n", vec3(l.origin_mm),
                     num(l.fan_deg), num(l.tilt_deg), l.samples);
  if (l.incidence_max_deg < 90) out += fmt::format("incidence_max_deg = {}\n", num(l.incidence_max_deg));
}

void write_cameras(std::string& out, const Scene& scene) {
  for (const auto& c : scene.cameras) {
    out += "\n[[camera]]\n";
    if (!c.name.empty()) out += fmt::format("name = {}\n", quoted(c.name));
    if (!c.camera_id.empty()) out += fmt::format("camera = {}\n", quoted(c.camera_id));
    else out += fmt::format("hres = {}\nvres = {}\npixel_um = {}\n", c.hres, c.vres, num(c.pixel_um));
    if (!c.lens_id.empty()) out += fmt::format("lens = {}\n", quoted(c.lens_id));
    else out += fmt::format("f_mm = {}\n", num(c.f_mm));
    if (c.focus_mm) out += fmt::format("focus_mm = {}\n", num(*c.focus_mm));
    if (c.f_number) out += fmt::format("f_number = {}\n", num(*c.f_number));
    if (c.blur_max_px != 1.0) out += fmt::format("blur_max_px = {}\n", num(c.blur_max_px));
    if (c.scheimpflug_deg != 0) out += fmt::format("scheimpflug_deg = {}\n", num(c.scheimpflug_deg));
    if (c.position_mm) {
      out += fmt::format("position_mm = {}\nrotate_deg = {}\n", vec3(*c.position_mm), vec3(c.rotate_deg));
    } else {
      out += fmt::format("standoff_mm = {}\ntilt_deg = {}\n", num(c.standoff_mm), num(c.tilt_deg));
    }
    out += fmt::format("side = {}\ntarget_mm = {}\n", c.side < 0 ? "\"-y\"" : "\"+y\"", vec3(c.target_mm));
    if (c.roi_rows[1] > 0) out += fmt::format("roi_rows = [{}, {}]\n", c.roi_rows[0], c.roi_rows[1]);
    if (!c.distortion.is_zero())
      out += fmt::format("distortion = {{ a = {}, p = {}, s = {} }}\n", list(c.distortion.a),
                         list(c.distortion.p), list(c.distortion.s));
    if (c.view_max_deg < 90) out += fmt::format("view_max_deg = {}\n", num(c.view_max_deg));
    if (c.row_time_us) out += fmt::format("row_time_us = {}\n", num(*c.row_time_us));
  }
}

void write_motion(std::string& out, const Scene& scene) {
  const MotionSpec& m = scene.motion;
  out += "\n[motion]\n";
  if (!m.poses_csv.empty()) out += fmt::format("poses_csv = {}\n", quoted(m.poses_csv.generic_string()));
  if (m.trigger_mm > 0) out += fmt::format("trigger_mm = {}\n", num(m.trigger_mm));
  else out += fmt::format("frame_rate_hz = {}\n", num(m.frame_rate_hz > 0 ? m.frame_rate_hz : 100.0));
  // The [motion] keys hold the first pass when it is a plain linear one; every other pass is a
  // [[motion.pass]] table.
  std::size_t first_extra = 0;
  if (!m.passes.empty() && m.passes[0].kind == PassKind::linear && m.passes[0].offset_mm.isZero()) {
    pass_keys(out, m.passes[0], true);
    first_extra = 1;
  }
  for (const auto& r : m.regions) {
    out += fmt::format("\n[[motion.region]]\nfrom_mm = {}\nto_mm = {}\n", num(r.from), num(r.to));
    if (r.trigger > 0) out += fmt::format("trigger_mm = {}\n", num(r.trigger));
    else out += fmt::format("frame_rate_hz = {}\n", num(r.frame_rate_hz));
  }
  for (std::size_t i = first_extra; i < m.passes.size(); ++i) {
    out += "\n[[motion.pass]]\n";
    pass_keys(out, m.passes[i], false);
  }
}

void write_noise(std::string& out, const Scene& scene) {
  const NoiseSpec& z = scene.noise;
  out += fmt::format("\n[noise]\nlaser_sigma_px = {}\nposition_sigma_mm = {}\nposition_mu_mm = {}\n"
                     "sync_jitter_us = {}\nseed = {}\n",
                     num(z.laser_sigma_px), vec3(z.position_sigma_mm), vec3(z.position_mu_mm),
                     num(z.sync_jitter_us), z.seed);
  if (z.model == NoiseModelKind::physics) {  // the keys as given (DESIGN.md "Stripe noise from physics")
    const PhysicsNoiseSpec& ph = z.physics;
    out += "model = \"physics\"\n";
    if (ph.wavelength_nm) out += fmt::format("wavelength_nm = {}\n", num(*ph.wavelength_nm));
    if (ph.line_width_mm) out += fmt::format("line_width_mm = {}\n", num(*ph.line_width_mm));
    if (ph.f_number) out += fmt::format("f_number = {}\n", num(*ph.f_number));
    if (ph.snr) out += fmt::format("snr = {}\n", num(*ph.snr));
    out += fmt::format("speckle_contrast = {}\npeak = \"{}\"\n", num(ph.speckle_contrast), ph.peak);
  }
}

void write_stripe(std::string& out, const Scene& scene) {
  if (const StripeSceneSpec& st = scene.stripe; st.any()) {
    out += "\n[stripe]\n";
    auto key = [&](const char* k, double v, bool set) {
      if (set) out += fmt::format("{} = {}\n", k, num(v));
    };
    key("line_width_mm", st.line_width_mm, st.line_width_mm > 0);
    key("power_mw", st.power_mw, st.power_mw > 0);
    key("wavelength_nm", st.wavelength_nm, st.wavelength_nm > 0);
    key("reflectance", st.reflectance, st.reflectance > 0);
    key("f_number", st.f_number, st.f_number > 0);
    key("exposure_us", st.exposure_us, st.exposure_us > 0);
    key("peak_electrons", st.peak_electrons, st.peak_electrons > 0);
    key("full_well_e", st.full_well_e, st.full_well_e > 0);
    key("read_noise_e", st.read_noise_e, st.read_noise_e >= 0);
    if (st.bit_depth > 0) out += fmt::format("bit_depth = {}\n", st.bit_depth);
    if (st.speckle) out += "speckle = true\n";
    if (st.speckle_model == SpeckleModel::column_1d) out += "speckle_model = \"1d\"\n";
    if (st.speckle_exact_grid) out += "speckle_grid = \"exact\"\n";
  }
}

void write_coverage(std::string& out, const Scene& scene) {
  const CoverageSpec& cv = scene.coverage;
  out += "\n[coverage]\n";
  if (cv.target == "groups") {
    std::string g;
    for (const auto& n : cv.groups) g += (g.empty() ? "" : ", ") + quoted(n);
    out += fmt::format("target = [{}]\n", g);
  } else {
    out += fmt::format("target = {}\n", quoted(cv.target));
  }
  if (cv.target == "reachable") {
    if (cv.cone_deg < 90) out += fmt::format("cone_deg = {}\n", num(cv.cone_deg));
    if (cv.view_max_deg < 90) out += fmt::format("view_max_deg = {}\n", num(cv.view_max_deg));
    if (cv.incidence_max_deg < 90) out += fmt::format("incidence_max_deg = {}\n", num(cv.incidence_max_deg));
  }
  if (cv.radius_mm > 0) out += fmt::format("radius_mm = {}\n", num(cv.radius_mm));
  if (cv.samples_per_mm2 > 0) out += fmt::format("samples_per_mm2 = {}\n", num(cv.samples_per_mm2));
}

void write_housing(std::string& out, const Scene& scene) {
  if (scene.housing.size_mm.maxCoeff() > 0 || scene.housing.clearance_mm > 0)
    out += fmt::format("\n[housing]\nsize_mm = {}\nclearance_mm = {}\n", vec3(scene.housing.size_mm),
                       num(scene.housing.clearance_mm));
}

void write_output(std::string& out, const Scene& scene) {
  if (scene.image_frames.empty()) return;
  std::string f;
  for (int i : scene.image_frames) f += (f.empty() ? "" : ", ") + std::to_string(i);
  out += fmt::format("\n[output]\nimages = [{}]\n", f);
}

void write_features(std::string& out, const Scene& scene) {
  for (const auto& ft : scene.features) {
    out += fmt::format("\n[[feature]]\nname = {}\nkind = {}\ngroup = {}\n", quoted(ft.name), quoted(ft.kind),
                       quoted(ft.group));
    if (!ft.group2.empty()) out += fmt::format("group2 = {}\n", quoted(ft.group2));
    out += fmt::format("tolerance_mm = {}\n", num(ft.tolerance_mm));
    if (ft.nominal_mm != 0) out += fmt::format("nominal_mm = {}\n", num(ft.nominal_mm));
  }
}

void write_instance(std::string& out, const Scene& scene) {
  const InstanceVariation& iv = scene.instance;
  if (iv.any())
    out += fmt::format("\n[instance]\nscale_sigma = {}\ntranslate_sigma_mm = {}\nrotate_sigma_deg = {}\n",
                       num(iv.scale_sigma), vec3(iv.translate_sigma_mm), vec3(iv.rotate_sigma_deg));
}

void write_requirements(std::string& out, const Scene& scene) {
  const RequirementsSpec& rq = scene.requirements;
  if (!(rq.px_mm > 0 || rq.py_mm > 0 || rq.pz_mm > 0 || rq.ps_surface_mm > 0 || rq.coverage > 0 ||
        rq.cycle_time_s > 0))
    return;
  out += "\n[requirements]\n";
  if (rq.px_mm > 0) out += fmt::format("px_mm = {}\n", num(rq.px_mm));
  if (rq.py_mm > 0) out += fmt::format("py_mm = {}\n", num(rq.py_mm));
  if (rq.pz_mm > 0) out += fmt::format("pz_mm = {}\n", num(rq.pz_mm));
  if (rq.ps_surface_mm > 0) out += fmt::format("ps_surface_mm = {}\n", num(rq.ps_surface_mm));
  if (rq.quantile != 0.95) out += fmt::format("quantile = {}\n", num(rq.quantile));
  if (rq.coverage > 0) out += fmt::format("coverage = {}\n", num(rq.coverage));
  if (rq.cycle_time_s > 0) out += fmt::format("cycle_time_s = {}\n", num(rq.cycle_time_s));
}

}  // namespace detail

std::string scene_to_toml(const Scene& scene) {
  std::string out = "# lts scene (written by scene_to_toml). Lengths mm, angles deg.\n\n";
  detail::write_scene_sections(out, scene);
  return out;
}

}  // namespace lts::sim
