// The TOML scene reader: one reader per section, on the checked reader of scene_reader.hpp (every
// value checked, errors with file:line); the sections listed once in kSceneSections.
#include "lts/sim/scene.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "lts/calc/stripe_noise.hpp"
#include "lts/sim/mesh.hpp"
#include "scene_reader.hpp"
#include "scene_sections.hpp"

namespace lts::sim {

bool NoiseSpec::any() const {
  return model == NoiseModelKind::physics || laser_sigma_px > 0 || position_sigma_mm.squaredNorm() > 0 ||
         position_mu_mm.squaredNorm() > 0 || sync_jitter_us > 0;
}

bool StripeSceneSpec::any() const {
  return line_width_mm > 0 || power_mw > 0 || wavelength_nm > 0 || reflectance > 0 || f_number > 0 ||
         exposure_us > 0 || peak_electrons > 0 || full_well_e > 0 || read_noise_e >= 0 || bit_depth > 0 ||
         speckle || speckle_model != SpeckleModel::screen_2d || speckle_exact_grid;
}

bool InstanceVariation::any() const {
  return scale_sigma > 0 || translate_sigma_mm.squaredNorm() > 0 || rotate_sigma_deg.squaredNorm() > 0;
}

namespace {

using detail::as_table;
using detail::Ctx;
using detail::Section;
using detail::table_array;

Placement read_placement(Section& s) {
  Placement p;
  if (const toml::node* n = s.find("scale")) {
    if (n->is_number()) p.scale.setConstant(s.check_number(n, "scale", 0, INFINITY, true));
    else {
      const auto v = s.numbers(n, "scale", 3, 3, 1e-300);
      p.scale = Eigen::Vector3d(v[0], v[1], v[2]);
    }
  }
  if (auto t = s.vec3("translate_mm")) p.translate_mm = *t;
  if (auto r = s.vec3("rotate_deg", -360, 360)) p.rotate_deg = *r;
  return p;
}

// units, up and deflection_mm: how the mesh file becomes the part frame (DESIGN.md "CAD import and
// units"); empty or 0 for the format's default.
PartUnits read_units(Section& s) {
  PartUnits u;
  if (auto v = s.string("units")) {
    if (*v != "mm" && *v != "cm" && *v != "m" && *v != "in")
      s.fail(s.find("units"), fmt::format("'units' must be mm, cm, m or in (got \"{}\")", *v));
    u.units = *v;
  }
  if (auto v = s.string("up")) {
    if (*v != "z" && *v != "y") s.fail(s.find("up"), fmt::format("'up' must be z or y (got \"{}\")", *v));
    u.up = *v;
  }
  u.deflection_mm = s.number("deflection_mm", 0, 0, INFINITY, true);
  return u;
}

calc::Distortion read_distortion(const Ctx& ctx, const toml::node& n) {
  Section s(ctx, as_table(ctx, n, "distortion"), "camera.distortion");
  calc::Distortion d;
  auto fill = [&](const char* key, auto& arr) {
    if (const toml::node* e = s.find(key)) {
      const auto v = s.numbers(e, key, 1, arr.size());
      for (std::size_t i = 0; i < v.size(); ++i) arr[i] = v[i];
    }
  };
  fill("a", d.a);
  fill("p", d.p);
  fill("s", d.s);
  s.finish();
  return d;
}

void read_part(const Ctx& ctx, const toml::table& root, [[maybe_unused]] const catalog::Catalog& devices,
               Scene& scene) {
  // [part]
  {
    const toml::node* n = root.get("part");
    if (!n) ctx.fail(nullptr, "[part] is required (with mesh = \"file.obj\")");
    Section s(ctx, as_table(ctx, *n, "part"), "part");
    scene.part_mesh = s.path("mesh");
    scene.part_units = read_units(s);
    scene.part = read_placement(s);
    s.finish();
  }
}

void read_fixtures(const Ctx& ctx, const toml::table& root, [[maybe_unused]] const catalog::Catalog& devices,
                   Scene& scene) {
  // [[fixture]]
  for (const toml::table* t : table_array(ctx, root, "fixture")) {
    Section s(ctx, *t, "fixture");
    FixtureSpec f;
    f.mesh = s.path("mesh");
    f.units = read_units(s);
    f.placement = read_placement(s);
    s.finish();
    scene.fixtures.push_back(f);
  }
}

void read_laser(const Ctx& ctx, const toml::table& root, [[maybe_unused]] const catalog::Catalog& devices,
                Scene& scene) {
  // [[laser]]
  {
    auto lasers = table_array(ctx, root, "laser");
    if (lasers.size() > 1) ctx.fail(lasers[1], "one [[laser]] per scene is supported");
    if (!lasers.empty()) {
      Section s(ctx, *lasers[0], "laser");
      LaserSpec& l = scene.laser;
      if (auto id = s.string("laser")) {
        l.catalog_id = *id;
        try {
          l.fan_deg = devices.laser(*id).fan_deg;
          l.wavelength_nm = devices.laser(*id).wavelength_nm;
        } catch (const catalog::UnknownIdError& e) {
          s.fail(s.table().get("laser"), e.what());
        }
      }
      if (auto o = s.vec3("origin_mm")) l.origin_mm = *o;
      l.fan_deg = s.number("fan_deg", l.fan_deg, 0, 179, true);
      l.tilt_deg = s.number("tilt_deg", l.tilt_deg, -80, 80);
      l.samples = s.integer("samples", l.samples, 2, 1 << 20);
      l.incidence_max_deg = s.number("incidence_max_deg", l.incidence_max_deg, 0, 90, true);
      s.finish();
    }
  }
}

void read_cameras(const Ctx& ctx, const toml::table& root, [[maybe_unused]] const catalog::Catalog& devices,
                  Scene& scene) {
  // [[camera]]
  {
    auto cams = table_array(ctx, root, "camera");
    if (cams.empty()) ctx.fail(nullptr, "at least one [[camera]] is required");
    int index = 0;
    for (const toml::table* t : cams) {
      Section s(ctx, *t, "camera");
      CameraSpec c;
      c.name = s.string("name").value_or(fmt::format("camera{}", index));
      if (auto id = s.string("camera")) {
        c.camera_id = *id;
        try {
          c.device = devices.camera(*id);
        } catch (const catalog::UnknownIdError& e) {
          s.fail(t->get("camera"), e.what());
        }
        c.hres = c.device->hres;
        c.vres = c.device->vres;
        c.pixel_um = c.device->pixel_um;
      }
      if (auto id = s.string("lens")) {
        c.lens_id = *id;
        try {
          c.lens = devices.lens(*id);
        } catch (const catalog::UnknownIdError& e) {
          s.fail(t->get("lens"), e.what());
        }
        c.f_mm = c.lens->f_mm;
      }
      for (const char* key : {"hres", "vres", "pixel_um", "f_mm"})
        if (!c.camera_id.empty() && (std::string(key) != "f_mm") && t->get(key))
          s.fail(t->get(key), fmt::format("'{}' conflicts with camera = \"{}\"", key, c.camera_id));
      if (!c.lens_id.empty() && t->get("f_mm"))
        s.fail(t->get("f_mm"), fmt::format("'f_mm' conflicts with lens = \"{}\"", c.lens_id));
      c.hres = s.integer("hres", c.hres, 1, 100000);
      c.vres = s.integer("vres", c.vres, 1, 100000);
      c.pixel_um = s.number("pixel_um", c.pixel_um, 0, 1000, true);
      c.f_mm = s.number("f_mm", c.f_mm, 0, 1e5, true);
      if (c.hres == 0 || c.vres == 0 || c.pixel_um == 0)
        s.fail(nullptr, "needs camera = \"ID\" or hres, vres and pixel_um");
      if (c.f_mm == 0) s.fail(nullptr, "needs lens = \"ID\" or f_mm");
      if (t->get("focus_mm")) c.focus_mm = s.number("focus_mm", 0, c.f_mm, INFINITY, true);  // beyond f
      if (t->get("f_number")) {
        c.f_number = s.number("f_number", 0, 0, 1000, true);
        if (c.lens && (*c.f_number < c.lens->f_number_min || *c.f_number > c.lens->f_number_max))
          s.fail(t->get("f_number"), fmt::format("'f_number' {} is outside lens \"{}\"'s range F{} to F{}",
                                                 *c.f_number, c.lens_id, c.lens->f_number_min,
                                                 c.lens->f_number_max));
      }
      c.blur_max_px = s.number("blur_max_px", 1.0, 0, 1e6, true);
      c.scheimpflug_deg = s.number("scheimpflug_deg", 0.0, -80, 80);  // DESIGN.md "Optics"
      if (auto side = s.string("side")) {
        if (*side == "-y") c.side = -1;
        else if (*side == "+y") c.side = +1;
        else s.fail(t->get("side"), fmt::format("'side' must be \"-y\" or \"+y\" (got \"{}\")", *side));
      }
      if (auto p = s.vec3("position_mm")) {
        c.position_mm = *p;
        if (auto r = s.vec3("rotate_deg", -360, 360)) c.rotate_deg = *r;
        if (t->get("standoff_mm") || t->get("tilt_deg"))
          s.fail(t->get("position_mm"), "'position_mm' conflicts with standoff_mm/tilt_deg");
      } else {
        c.standoff_mm = s.number("standoff_mm", 0, 0, INFINITY, true);
        if (c.standoff_mm == 0) s.fail(nullptr, "needs standoff_mm (or an explicit position_mm)");
        c.tilt_deg = s.number("tilt_deg", 30, 0, 90);
        if (c.tilt_deg == 0 || c.tilt_deg == 90)
          s.fail(t->get("tilt_deg"), fmt::format("'tilt_deg' {} cannot triangulate: use 0 < tilt < 90",
                                                 c.tilt_deg));
      }
      if (auto tg = s.vec3("target_mm")) c.target_mm = *tg;
      if (const toml::node* n = s.find("roi_rows")) {
        // Bounded by the sensor before the cast to int (fuzz_scene: [1e10, 200] was undefined behaviour).
        const auto v = s.numbers(n, "roi_rows", 2, 2, 0, c.vres);
        if (v[0] != std::floor(v[0]) || v[1] != std::floor(v[1]))
          s.fail(n, "'roi_rows' must be two integers [first, count]");
        c.roi_rows = {static_cast<int>(v[0]), static_cast<int>(v[1])};
        if (c.roi_rows[1] < 1 || c.roi_rows[0] + c.roi_rows[1] > c.vres)
          s.fail(n, fmt::format("'roi_rows' [{}, {}] must lie within the sensor's {} rows",
                                c.roi_rows[0], c.roi_rows[1], c.vres));
      }
      if (const toml::node* n = s.find("distortion")) c.distortion = read_distortion(ctx, *n);
      c.view_max_deg = s.number("view_max_deg", 90, 0, 90, true);
      // Rolling shutter's row time (DESIGN.md "Rolling shutter"); a catalogue camera's own when absent.
      if (t->get("row_time_us")) c.row_time_us = s.number("row_time_us", 0, 0, 1e4);
      s.finish();
      scene.cameras.push_back(c);
      ++index;
    }
  }
}

void read_motion(const Ctx& ctx, const toml::table& root, [[maybe_unused]] const catalog::Catalog& devices,
                 Scene& scene) {
  // [motion]
  {
    MotionSpec& m = scene.motion;
    PassSpec first;
    bool have_pass_keys = false;
    if (const toml::node* n = root.get("motion")) {
      const toml::table& mt = as_table(ctx, *n, "motion");
      Section s(ctx, mt, "motion");
      if (mt.get("speed_mm_s")) have_pass_keys = true;
      first.speed = s.number("speed_mm_s", 100, 0, INFINITY, true);
      first.accel = s.number("accel_mm_s2", 0, 0);
      first.start = s.opt_number("start_mm");
      first.end = s.opt_number("end_mm");
      if (first.start && first.end && *first.end <= *first.start)
        s.fail(mt.get("end_mm"), fmt::format("'end_mm' ({}) must be greater than 'start_mm' ({})",
                                             *first.end, *first.start));
      m.frame_rate_hz = s.number("frame_rate_hz", 0, 0, INFINITY, true);
      m.trigger_mm = s.number("trigger_mm", 0, 0, INFINITY, true);
      if (mt.get("frame_rate_hz") && mt.get("trigger_mm"))
        s.fail(mt.get("trigger_mm"), "give one of 'frame_rate_hz' and 'trigger_mm', not both");
      if (m.frame_rate_hz == 0 && m.trigger_mm == 0) m.frame_rate_hz = 100;
      if (const toml::node* pc = s.find("poses_csv")) {
        auto str = pc->as_string();
        if (!str) s.fail(pc, "'poses_csv' must be a file name");
        m.poses_csv = str->get();
        if (m.poses_csv.is_relative()) m.poses_csv = ctx.dir / m.poses_csv;
      }
      if (const toml::node* pn = s.find("pass")) {
        auto arr = pn->as_array();
        if (!arr) s.fail(pn, "'pass' must be [[motion.pass]] tables");
        for (const auto& e : *arr) {
          Section ps(ctx, as_table(ctx, e, "motion.pass"), "motion.pass");
          PassSpec p;
          const std::string kind = ps.string("kind").value_or("linear");
          if (kind == "linear") p.kind = PassKind::linear;
          else if (kind == "rotary") p.kind = PassKind::rotary;
          else ps.fail(ps.table().get("kind"), fmt::format("'kind' must be \"linear\" or \"rotary\" (got \"{}\")", kind));
          const char* sp = p.kind == PassKind::linear ? "speed_mm_s" : "speed_deg_s";
          const char* ac = p.kind == PassKind::linear ? "accel_mm_s2" : "accel_deg_s2";
          const char* st = p.kind == PassKind::linear ? "start_mm" : "start_deg";
          const char* en = p.kind == PassKind::linear ? "end_mm" : "end_deg";
          p.speed = ps.number(sp, first.speed, 0, INFINITY, true);
          p.accel = ps.number(ac, 0, 0);
          p.start = ps.opt_number(st);
          p.end = ps.opt_number(en);
          if (p.kind == PassKind::rotary && (!p.start || !p.end))
            ps.fail(nullptr, "a rotary pass needs start_deg and end_deg");
          if (p.start && p.end && *p.end <= *p.start)
            ps.fail(ps.table().get(en), fmt::format("'{}' must be greater than '{}'", en, st));
          if (auto a = ps.vec3("axis_point_mm")) p.axis_point_mm = *a;
          if (auto a = ps.vec3("axis_dir")) {
            if (a->norm() == 0) ps.fail(ps.table().get("axis_dir"), "'axis_dir' must not be zero");
            p.axis_dir = a->normalized();
          }
          if (auto o = ps.vec3("offset_mm")) p.offset_mm = *o;
          ps.finish();
          m.passes.push_back(p);
        }
      }
      if (const toml::node* rn = s.find("region")) {
        auto arr = rn->as_array();
        if (!arr) s.fail(rn, "'region' must be [[motion.region]] tables");
        for (const auto& e : *arr) {
          Section rs(ctx, as_table(ctx, e, "motion.region"), "motion.region");
          FrameRegion r;
          r.from = rs.number("from_mm", 0);
          r.to = rs.number("to_mm", 0);
          if (r.to <= r.from) rs.fail(rs.table().get("to_mm"), "'to_mm' must be greater than 'from_mm'");
          r.frame_rate_hz = rs.number("frame_rate_hz", 0, 0, INFINITY, true);
          r.trigger = rs.number("trigger_mm", 0, 0, INFINITY, true);
          if ((r.frame_rate_hz > 0) == (r.trigger > 0))
            rs.fail(nullptr, "give one of 'frame_rate_hz' and 'trigger_mm'");
          rs.finish();
          m.regions.push_back(r);
        }
      }
      s.finish();
    }
    if (m.passes.empty() || have_pass_keys) m.passes.insert(m.passes.begin(), first);
    if (m.frame_rate_hz == 0 && m.trigger_mm == 0) m.frame_rate_hz = 100;
  }
}

// [noise] model and the physics model's keys; resolves them against the laser, the cameras and
// [stripe] (all read before [noise], kSceneSections) and the catalogue (DESIGN.md "Stripe noise
// from physics").
void read_physics_noise(Section& s, const catalog::Catalog& devices, Scene& scene) {
  NoiseSpec& z = scene.noise;
  PhysicsNoiseSpec& ph = z.physics;
  const std::string model = s.choice("model", {"analytic", "physics"});
  ph.wavelength_nm = s.opt_number("wavelength_nm", 1e-9, INFINITY);
  ph.line_width_mm = s.opt_number("line_width_mm", 1e-9, INFINITY);
  ph.f_number = s.opt_number("f_number", 0.1, 1000);
  ph.snr = s.opt_number("snr", 1e-9, INFINITY);
  ph.speckle_contrast = s.number("speckle_contrast", 1.0, 0, 1);
  ph.peak = s.choice("peak", {"cog", "gauss", "zero"});
  const bool physics = model == "physics";
  if (!physics) {
    for (const char* k : {"wavelength_nm", "line_width_mm", "f_number", "snr", "speckle_contrast", "peak"})
      if (s.table().get(k)) s.fail(s.table().get(k), fmt::format("'{}' needs model = \"physics\"", k));
    return;
  }
  z.model = NoiseModelKind::physics;
  // One value per quantity for this model and the rendered stripe ([stripe], read before):
  // the wavelength, the line width and the F-number given in one section serve both; given in
  // both, they must agree (DESIGN.md "Stripe noise from physics"). ph keeps what [noise] gave
  // (the scene is written back as given).
  const StripeSceneSpec& st = scene.stripe;
  auto shared = [&](const char* key, const std::optional<double>& noise_value, double stripe_value) {
    if (!(stripe_value > 0)) return noise_value;
    if (noise_value && *noise_value != stripe_value)
      s.fail(s.table().get(key), fmt::format("'{}' = {:g} and [stripe] {} = {:g} differ: it is one quantity for the "
                                             "physics noise model and the rendered stripe; give it once",
                                             key, *noise_value, key, stripe_value));
    return std::optional<double>(stripe_value);
  };
  const std::optional<double> wavelength_nm = shared("wavelength_nm", ph.wavelength_nm, st.wavelength_nm);
  const std::optional<double> line_width_mm = shared("line_width_mm", ph.line_width_mm, st.line_width_mm);
  const std::optional<double> f_number = shared("f_number", ph.f_number, st.f_number);
  const catalog::Laser* laser = scene.laser.catalog_id.empty() ? nullptr : &devices.laser(scene.laser.catalog_id);
  if (wavelength_nm) ph.wavelength_used_nm = *wavelength_nm;
  else if (laser) ph.wavelength_used_nm = laser->wavelength_nm;
  else s.fail(nullptr, "model = \"physics\" needs 'wavelength_nm' (or a catalogue laser: [[laser]] laser = ID)");
  if (line_width_mm) {
    ph.line_width_used_mm = *line_width_mm;
  } else if (laser) {
    ph.line_width_used_mm = laser->line_width_mm;
    ph.line_width_vs_distance = laser->line_width_vs_distance;
  } else {
    s.fail(nullptr, "model = \"physics\" needs 'line_width_mm' (or a catalogue laser: [[laser]] laser = ID)");
  }
  ph.cameras.clear();
  for (const CameraSpec& c : scene.cameras) {
    PhysicsNoiseSpec::PerCamera pc;
    pc.f_mm = c.f_mm;
    // The F-number: given, else the lens' (catalog::Lens::working_f_number, the one place).
    if (f_number) pc.f_number = *f_number;
    else if (c.f_number) pc.f_number = *c.f_number;  // the camera's aperture (DESIGN.md "Optics")
    else if (c.lens) pc.f_number = c.lens->working_f_number();
    else
      s.fail(nullptr, fmt::format("model = \"physics\" needs 'f_number' (camera '{}' names no catalogue lens)", c.name));
    // The light budget's sensor, one for the rendered stripe and this model (DESIGN.md "The SNR"):
    // the scene's [stripe] values where given, else the catalogue camera's, else calc's defaults.
    calc::WellFillBudget budget;  // calc/stripe_noise.hpp: its defaults where neither has a figure
    if (st.full_well_e > 0) budget.full_well_e = st.full_well_e;
    else if (c.device && c.device->full_well_e) budget.full_well_e = *c.device->full_well_e;
    if (st.read_noise_e >= 0) budget.read_noise_e = st.read_noise_e;
    else if (c.device && c.device->read_noise_e) budget.read_noise_e = *c.device->read_noise_e;
    // [noise] snr alone: white noise at it; else the shot and read noise (calc::PeakNoise) of
    // [stripe] peak_electrons at the line's peak where given, else of the budget's well fill
    calc::PeakNoise pn;
    if (ph.snr) {
      pn = calc::PeakNoise{*ph.snr, 0.0};
    } else if (st.peak_electrons > 0) {
      if (st.peak_electrons > budget.full_well_e)
        s.fail(nullptr, fmt::format("model = \"physics\": [stripe] peak_electrons = {} exceeds the full well of {} e- "
                                    "(camera '{}'): the model has no saturated line; lower it or give [noise] snr",
                                    st.peak_electrons, budget.full_well_e, c.name));
      pn = calc::peak_noise_from_electrons(st.peak_electrons, budget.read_noise_e);
    } else {
      pn = calc::peak_noise_from_light_budget(budget);
    }
    pc.snr = pn.snr;
    pc.shot_fraction = pn.shot_fraction;
    ph.cameras.push_back(pc);
  }
}

void read_noise(const Ctx& ctx, const toml::table& root, [[maybe_unused]] const catalog::Catalog& devices,
                Scene& scene) {
  // [noise]
  if (const toml::node* n = root.get("noise")) {
    Section s(ctx, as_table(ctx, *n, "noise"), "noise");
    NoiseSpec& z = scene.noise;
    z.laser_sigma_px = s.number("laser_sigma_px", 0, 0);
    if (auto v = s.vec3("position_sigma_mm", 0)) z.position_sigma_mm = *v;
    if (auto v = s.vec3("position_mu_mm")) z.position_mu_mm = *v;
    z.sync_jitter_us = s.number("sync_jitter_us", 0, 0);
    z.seed = static_cast<std::uint64_t>(s.number("seed", 1, 0, 9.0e15));
    read_physics_noise(s, devices, scene);
    s.finish();
  }
}

void read_stripe(const Ctx& ctx, const toml::table& root, [[maybe_unused]] const catalog::Catalog& devices,
                 Scene& scene) {
  // [stripe]
  if (const toml::node* n = root.get("stripe")) {
    Section s(ctx, as_table(ctx, *n, "stripe"), "stripe");
    StripeSceneSpec& z = scene.stripe;
    z.line_width_mm = s.number("line_width_mm", 0, 0, INFINITY, true);
    z.power_mw = s.number("power_mw", 0, 0, INFINITY, true);
    z.wavelength_nm = s.number("wavelength_nm", 0, 200, 2000);
    z.reflectance = s.number("reflectance", 0, 0, 1, true);
    z.f_number = s.number("f_number", 0, 0.5, 64);
    z.exposure_us = s.number("exposure_us", 0, 0, INFINITY, true);
    z.peak_electrons = s.number("peak_electrons", 0, 0, INFINITY, true);
    z.full_well_e = s.number("full_well_e", 0, 1, INFINITY);
    z.read_noise_e = s.number("read_noise_e", -1, 0);
    z.bit_depth = s.integer("bit_depth", 0, 1, 24);
    z.speckle = s.boolean("speckle", false);
    // The speckle's model and the 2D screen's grid (DESIGN.md "Speckle simulation").
    z.speckle_model = s.choice("speckle_model", {"2d", "1d"}) == "1d" ? SpeckleModel::column_1d : SpeckleModel::screen_2d;
    z.speckle_exact_grid = s.choice("speckle_grid", {"coarse", "exact"}) == "exact";
    if (!z.speckle)
      for (const char* k : {"speckle_model", "speckle_grid"})
        if (s.table().get(k)) s.fail(s.table().get(k), fmt::format("'{}' needs speckle = true", k));
    if (const toml::node* g = s.table().get("speckle_grid"); g && z.speckle_model == SpeckleModel::column_1d)
      s.fail(g, "'speckle_grid' needs speckle_model = \"2d\" (the 1D screen per column has its own grid)");
    s.finish();
  }
}

void read_instance(const Ctx& ctx, const toml::table& root, [[maybe_unused]] const catalog::Catalog& devices,
                   Scene& scene) {
  // [instance]: part instance variation for Monte Carlo (paper 3.3)
  if (const toml::node* n = root.get("instance")) {
    Section s(ctx, as_table(ctx, *n, "instance"), "instance");
    scene.instance.scale_sigma = s.number("scale_sigma", 0, 0, 0.5);
    if (auto v = s.vec3("translate_sigma_mm", 0)) scene.instance.translate_sigma_mm = *v;
    if (auto v = s.vec3("rotate_sigma_deg", 0, 10)) scene.instance.rotate_sigma_deg = *v;
    s.finish();
  }
}

void read_coverage(const Ctx& ctx, const toml::table& root, [[maybe_unused]] const catalog::Catalog& devices,
                   Scene& scene) {
  // [coverage]
  if (const toml::node* n = root.get("coverage")) {
    Section s(ctx, as_table(ctx, *n, "coverage"), "coverage");
    if (const toml::node* tn = s.find("target")) {
      if (auto str = tn->as_string()) {
        scene.coverage.target = str->get();
        if (scene.coverage.target != "all" && scene.coverage.target != "up" && scene.coverage.target != "reachable")
          scene.coverage.groups = {scene.coverage.target}, scene.coverage.target = "groups";
      } else if (auto arr = tn->as_array()) {
        scene.coverage.target = "groups";
        for (const auto& e : *arr) {
          auto gs = e.as_string();
          if (!gs) s.fail(&e, "'target' groups must be strings");
          scene.coverage.groups.push_back(gs->get());
        }
        if (scene.coverage.groups.empty()) s.fail(tn, "'target' must name at least one group");
      } else {
        s.fail(tn, "'target' must be \"reachable\", \"all\", \"up\" or a list of group names");
      }
    }
    scene.coverage.cone_deg = s.number("cone_deg", 90, 0, 90, true);
    scene.coverage.view_max_deg = s.number("view_max_deg", 90, 0, 90, true);
    scene.coverage.incidence_max_deg = s.number("incidence_max_deg", 90, 0, 90, true);
    // Bounds against absurd values (issue 11): a radius below 0.1 um put every point of a scan in
    // one grid cell after an int overflow (the coverage query never ended); more than 1e6 samples
    // per mm2 (one per um2) overflowed the per-triangle sample count. 0 means the default for both.
    if (const toml::node* rn = s.find("radius_mm")) {
      scene.coverage.radius_mm = s.check_number(rn, "radius_mm", 0, 1e4, false);
      if (scene.coverage.radius_mm > 0 && scene.coverage.radius_mm < 1e-4)
        s.fail(rn, fmt::format("'radius_mm' must be 0 (the default) or in [0.0001, 10000] mm (got {})",
                               scene.coverage.radius_mm));
    }
    scene.coverage.samples_per_mm2 = s.number("samples_per_mm2", 0, 0, 1e6);
    s.finish();
  }
}

void read_housing(const Ctx& ctx, const toml::table& root, [[maybe_unused]] const catalog::Catalog& devices,
                  Scene& scene) {
  // [housing]
  if (const toml::node* n = root.get("housing")) {
    Section s(ctx, as_table(ctx, *n, "housing"), "housing");
    if (auto v = s.vec3("size_mm", 0)) scene.housing.size_mm = *v;
    scene.housing.clearance_mm = s.number("clearance_mm", 0, 0);
    s.finish();
  }
}

void read_output(const Ctx& ctx, const toml::table& root, [[maybe_unused]] const catalog::Catalog& devices,
                 Scene& scene) {
  // [output]
  if (const toml::node* n = root.get("output")) {
    Section s(ctx, as_table(ctx, *n, "output"), "output");
    if (const toml::node* in = s.find("images")) {
      if (auto a = in->as_array()) {
        for (const auto& e : *a) {
          auto i = e.as_integer();
          if (!i || i->get() < 0 || i->get() > INT32_MAX)
            s.fail(&e, "'images' must list frame numbers (integers >= 0)");
          // A frame listed twice would write one output file twice (found by the bad-input tests).
          if (std::find(scene.image_frames.begin(), scene.image_frames.end(), i->get()) != scene.image_frames.end())
            s.fail(&e, fmt::format("'images' lists frame {} twice", i->get()));
          scene.image_frames.push_back(static_cast<int>(i->get()));
        }
      } else if (auto b = in->as_boolean()) {
        if (b->get()) scene.image_frames = {0};
      } else {
        s.fail(in, "'images' must be true/false or a list of frame numbers");
      }
    }
    s.finish();
  }
}

void read_requirements(const Ctx& ctx, const toml::table& root, [[maybe_unused]] const catalog::Catalog& devices,
                       Scene& scene) {
  // [requirements]
  if (const toml::node* n = root.get("requirements")) {
    Section s(ctx, as_table(ctx, *n, "requirements"), "requirements");
    RequirementsSpec& r = scene.requirements;
    r.px_mm = s.number("px_mm", 0, 0);
    r.py_mm = s.number("py_mm", 0, 0);
    r.pz_mm = s.number("pz_mm", 0, 0);
    r.ps_surface_mm = s.number("ps_surface_mm", 0, 0);
    r.coverage = s.number("coverage", 0, 0, 1);
    r.cycle_time_s = s.number("cycle_time_s", 0, 0);
    r.quantile = s.number("quantile", 0.95, 0.5, 1);
    s.finish();
  }
}

// Moved verbatim from parse_scene.
void read_features(const Ctx& ctx, const toml::table& root, [[maybe_unused]] const catalog::Catalog& devices,
                   Scene& scene) {
  // [[feature]]
  for (const toml::table* t : table_array(ctx, root, "feature")) {
    Section s(ctx, *t, "feature");
    FeatureSpec f;
    auto name = s.string("name");
    if (!name) s.fail(nullptr, "'name' is required");
    f.name = *name;
    // `kind` and what it needs (group2) are checked by lts_uncertainty against its table of
    // feature kinds (uncertainty::check_features), from the lines kept here.
    f.kind = s.string("kind").value_or("");
    f.line = static_cast<int>(t->source().begin.line);
    if (const toml::node* k = t->get("kind")) f.kind_line = static_cast<int>(k->source().begin.line);
    auto g = s.string("group");
    if (!g) s.fail(nullptr, "'group' is required");
    f.group = *g;
    f.group2 = s.string("group2").value_or("");
    f.tolerance_mm = s.number("tolerance_mm", 0, 0, INFINITY, true);
    if (f.tolerance_mm == 0) s.fail(nullptr, "'tolerance_mm' is required (> 0)");
    f.nominal_mm = s.number("nominal_mm", 0);
    s.finish();
    scene.features.push_back(f);
  }
}

// The scene's sections, in the order they are read and written: the one list of them. Each has
// its reader above and its writer in scene_writer.cpp (scene_sections.hpp); unknown sections are
// refused naming the known ones in this order, and scene_to_toml writes them in it.
// To add a section: its reader above, its writer, an entry here, and its keys in README.md's
// scene table (docs/ARCHITECTURE.md "add a scene key").
using SectionReaderFn = void (*)(const Ctx&, const toml::table&, const catalog::Catalog&, Scene&);
struct SceneSection {
  std::string_view name;
  SectionReaderFn read;
  detail::SectionWriterFn write;
};
constexpr SceneSection kSceneSections[] = {
    {"part", read_part, detail::write_part},
    {"fixture", read_fixtures, detail::write_fixtures},
    {"laser", read_laser, detail::write_laser},
    {"camera", read_cameras, detail::write_cameras},
    {"motion", read_motion, detail::write_motion},
    {"stripe", read_stripe, detail::write_stripe},  // before [noise]: the physics model takes its sensor
    {"noise", read_noise, detail::write_noise},
    {"coverage", read_coverage, detail::write_coverage},
    {"housing", read_housing, detail::write_housing},
    {"output", read_output, detail::write_output},
    {"feature", read_features, detail::write_features},
    {"instance", read_instance, detail::write_instance},
    {"requirements", read_requirements, detail::write_requirements},
};

}  // namespace

Scene parse_scene(const std::string& text, const std::filesystem::path& path_for_messages,
                  const catalog::Catalog& devices) {
  Ctx ctx{path_for_messages.string(), path_for_messages.parent_path()};
  toml::table root;
  try {
    root = toml::parse(text, ctx.file);
  } catch (const toml::parse_error& e) {
    throw InputError(fmt::format("{}:{}: {}", ctx.file, e.source().begin.line, e.description()));
  }
  std::string known;
  for (const SceneSection& sec : kSceneSections) known += fmt::format("{}{}", known.empty() ? "" : ", ", sec.name);
  for (const auto& [k, v] : root) {
    const std::string_view name = k.str();  // clang before 16 captures no structured binding
    if (std::none_of(std::begin(kSceneSections), std::end(kSceneSections),
                     [&](const SceneSection& sec) { return sec.name == name; }))
      ctx.fail(&v, fmt::format("unknown section '{}' (known: {})", name, known));
  }

  Scene scene;
  scene.file = path_for_messages;
  for (const SceneSection& sec : kSceneSections) sec.read(ctx, root, devices, scene);
  return scene;
}

void detail::write_scene_sections(std::string& out, const Scene& scene) {
  for (const SceneSection& sec : kSceneSections) sec.write(out, scene);
}

Scene read_scene(const std::filesystem::path& path, const catalog::Catalog& devices) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open the scene file", path.string()));
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_scene(ss.str(), path, devices);
}

}  // namespace lts::sim
