// The radiometric stripe image and its peak detection (lts/sim/stripe_image.hpp; DESIGN.md
// "Stripe image and peak detectors").
#include "lts/sim/stripe_image.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "lts/calc/stripe_noise.hpp"
#include "lts/sim/noise.hpp"

namespace lts::sim {

namespace {

constexpr double kPlanck_Js = 6.62607015e-34;   // CODATA 2018 (exact)
constexpr double kLight_m_s = 299792458.0;      // exact
constexpr int kMaxHalfWindow = 120;             // rows either side of the line's centre
constexpr std::size_t kMaxWindow = 2 * kMaxHalfWindow + 2;

// The standard normal distribution function.
double phi(double x) { return 0.5 * std::erfc(-x / std::numbers::sqrt2); }

// Catalogue QE (%) at wavelength_nm: linear between the published wavelengths, constant beyond.
std::optional<double> qe_at(const std::map<int, double>& qe_pct, double wavelength_nm) {
  if (qe_pct.empty()) return std::nullopt;
  auto hi = qe_pct.lower_bound(static_cast<int>(std::ceil(wavelength_nm)));
  if (hi == qe_pct.begin()) return hi->second / 100;
  if (hi == qe_pct.end()) return std::prev(hi)->second / 100;
  auto lo = std::prev(hi);
  const double w = (wavelength_nm - lo->first) / (hi->first - lo->first);
  return (lo->second + w * (hi->second - lo->second)) / 100;
}

}  // namespace

double StripeLaser::width_at_mm(double distance_mm) const {
  const auto& t = width_vs_distance;
  if (t.empty()) return line_width_mm;
  if (distance_mm <= t.front().first) return t.front().second;
  if (distance_mm >= t.back().first) return t.back().second;
  auto hi = std::lower_bound(t.begin(), t.end(), distance_mm, [](const auto& e, double d) { return e.first < d; });
  auto lo = std::prev(hi);
  const double w = (distance_mm - lo->first) / (hi->first - lo->first);
  return lo->second + w * (hi->second - lo->second);
}

StripeSpec stripe_spec(const Scene& scene, const catalog::Catalog& devices) {
  StripeSpec s;
  if (!scene.laser.catalog_id.empty()) {
    const catalog::Laser& l = devices.laser(scene.laser.catalog_id);
    s.laser.power_mw = l.power_mw;
    s.laser.wavelength_nm = l.wavelength_nm;
    s.laser.line_width_mm = l.line_width_mm;
    s.laser.width_vs_distance = l.line_width_vs_distance;
  }
  // The scene's [stripe] overrides of the laser (before the QE is read at its wavelength).
  // The wavelength, the line width and the F-number are one quantity each for the rendered stripe
  // and the physics noise model: [stripe]'s, else [noise]'s (the scene reader refuses two values
  // that differ).
  const StripeSceneSpec& o = scene.stripe;
  const PhysicsNoiseSpec& ph = scene.noise.physics;
  if (o.line_width_mm > 0) s.laser.line_width_mm = o.line_width_mm, s.laser.width_vs_distance.clear();
  else if (ph.line_width_mm) s.laser.line_width_mm = *ph.line_width_mm, s.laser.width_vs_distance.clear();
  if (o.power_mw > 0) s.laser.power_mw = o.power_mw;
  if (o.wavelength_nm > 0) s.laser.wavelength_nm = o.wavelength_nm;
  else if (ph.wavelength_nm) s.laser.wavelength_nm = *ph.wavelength_nm;
  for (const CameraSpec& c : scene.cameras) {
    StripeCamera sc;
    sc.pixel_um = c.pixel_um;
    if (c.lens && c.lens->f_number_min > 0) sc.f_number = c.lens->f_number_min;
    if (c.f_number) sc.f_number = *c.f_number;  // the camera's aperture (DESIGN.md "Optics"), as the physics noise
    if (c.device) {
      if (auto q = qe_at(c.device->qe_pct, s.laser.wavelength_nm)) sc.qe = *q;
      if (c.device->full_well_e) sc.full_well_e = *c.device->full_well_e;
      if (c.device->read_noise_e) sc.read_noise_e = *c.device->read_noise_e;
      sc.bit_depth = c.device->bit_depth;
    }
    s.cameras.push_back(sc);
  }
  // The scene's [stripe] overrides of the cameras and the budget.
  if (o.reflectance > 0) s.reflectance = o.reflectance;
  if (o.exposure_us > 0) s.exposure_us = o.exposure_us;
  if (o.peak_electrons > 0) s.peak_electrons = o.peak_electrons;
  s.speckle = o.speckle;
  s.speckle_model = o.speckle_model;
  s.speckle_exact_grid = o.speckle_exact_grid;
  for (StripeCamera& sc : s.cameras) {
    if (o.f_number > 0) sc.f_number = o.f_number;
    else if (ph.f_number) sc.f_number = *ph.f_number;
    if (o.full_well_e > 0) sc.full_well_e = o.full_well_e;
    if (o.read_noise_e >= 0) sc.read_noise_e = o.read_noise_e;
    if (o.bit_depth > 0) sc.bit_depth = o.bit_depth;
  }
  return s;
}

ColumnProfile column_profile(const Observation& o, const std::vector<CameraModel>& cameras, const LaserModel& laser,
                             const Trajectory& trajectory, const Simulator& simulator, const StripeSpec& spec) {
  const CameraModel& cam = cameras[static_cast<std::size_t>(o.camera)];
  const StripeCamera& sc = spec.cameras[static_cast<std::size_t>(o.camera)];
  const Eigen::Isometry3d& T_rig_from_table = trajectory.frames[static_cast<std::size_t>(o.frame)].T_rig_from_table;
  const Eigen::Vector3d p = T_rig_from_table * o.ideal_table;
  const Eigen::Vector3d n = T_rig_from_table.linear() * simulator.part_table().triangle_normal(o.triangle);
  const Eigen::Vector3d n_laser = laser.plane_normal();
  const Eigen::Vector3d ray = p - laser.origin_rig;
  const double range_mm = ray.norm();
  const double cos_inc = std::max(1e-3, std::abs(ray.dot(n)) / range_mm);
  // The sheet's Gaussian across its thickness: sigma = (1/e^2 full width) / 4. On the surface the
  // line is wider by 1 / sin(angle(n_laser, n)): a sheet offset delta along n_laser moves the line
  // by delta / |t| along the surface direction t = n_laser - (n_laser . n) n.
  const double sigma_sheet_mm = spec.laser.width_at_mm(range_mm) / 4;
  const Eigen::Vector3d t = n_laser - n_laser.dot(n) * n;
  const double t_norm = std::max(1e-3, t.norm());
  const Eigen::Vector3d across = t / t_norm * (sigma_sheet_mm / t_norm);  // one sigma on the surface
  const Eigen::Vector3d along = n_laser.cross(n).normalized();            // the line on the surface
  auto v_of = [&](const Eigen::Vector3d& x) { return cam.K.image_from_camera(cam.T_cam_from_rig * x); };
  const auto uv0 = v_of(p), uv_t = v_of(p + across), uv_l = v_of(p + along * sigma_sheet_mm);
  double sigma_geom_px = 1;
  if (uv0 && uv_t) {
    // The shift of the imaged line at a fixed column u: the image of `across` less its u part
    // carried along the imaged line's slope.
    const Eigen::Vector2d dt = *uv_t - *uv0;
    double dv = dt.y();
    if (uv_l) {
      const Eigen::Vector2d dl = *uv_l - *uv0;
      if (std::abs(dl.x()) > 1e-9 * dl.norm()) dv -= dt.x() * dl.y() / dl.x();
    }
    sigma_geom_px = std::abs(dv);
  }
  // Diffraction: the Airy core as a Gaussian of sigma = 0.21 lambda / NA, NA = 1 / (2 N_w) (Zhang,
  // Zerubia & Olivo-Marin, Applied Optics 46(10), 2007): 0.42 lambda N_w on the sensor, N_w = N (1 + m)
  // the working F-number at the camera's focus (CameraModel::working_f_number), the physics noise
  // model's blur (calc::diffraction_sigma_px, one function for both).
  const double pixel_um = sc.pixel_um > 0 ? sc.pixel_um : 5.0;
  // With an aperture (DESIGN.md "Optics") the depth of field's blur circle, diameter c: a uniform
  // disc, whose Gaussian equivalent has sigma c / 4 (the disc's variance per axis, c^2 / 16), as
  // the physics noise model adds it (calc::line_width_on_sensor_px).
  const double sigma_diffraction_px = calc::diffraction_sigma_px(spec.laser.wavelength_nm, cam.working_f_number(sc.f_number), pixel_um);
  const double sigma_defocus_px = cam.f_number ? 0.25 * cam.blur_px(cam.T_cam_from_rig * p) : 0.0;
  const double sigma_blur_px = std::hypot(sigma_diffraction_px, sigma_defocus_px);
  ColumnProfile prof;
  prof.v_px = o.uv.y();
  prof.sigma_px = std::max(std::hypot(sigma_geom_px, sigma_blur_px), 0.05);
  prof.sigma_geom_px = std::max(sigma_geom_px, 0.05);
  // The pupil's coherent cut-off on the sensor (DESIGN.md "Speckle simulation"): the entrance
  // pupil f / N seen from the image at the principal distance b, sin u' = (f / N) / (2 b), over
  // lambda, in cycles per pixel.
  const double b_mm = cam.K.fy_px * pixel_um * 1e-3;
  const double f_mm = cam.f_mm > 0 ? cam.f_mm : b_mm;
  prof.cutoff_per_px = (f_mm / sc.f_number) / (2 * b_mm) / (spec.laser.wavelength_nm * 1e-6) * (pixel_um * 1e-3);
  if (spec.peak_electrons > 0) {
    prof.peak_e = spec.peak_electrons;
    return prof;
  }
  // The light budget at the line's centre (DESIGN.md):
  //  sheet: power P spread over the line's length L = 2 r tan(fan / 2) and a Gaussian of sigma_sheet
  //    across: peak irradiance normal to the beam E_b = P / (L sqrt(2 pi) sigma_sheet);
  //  surface: E_s = E_b cos(incidence); Lambertian radiance rho E_s / pi;
  //  sensor: image irradiance E_i = pi L T / (4 N^2 (1 + m)^2) = rho E_s / (4 N^2 (1 + m)^2)
  //    (the camera equation on axis, lens transmission T = 1; Smith, Modern Optical Engineering,
  //    4th ed., 2008, ch. 9), m = b / z the magnification at the point's depth z, the peak
  //    lowered by the blur by sigma_geom / sigma;
  //  electrons: E_i pixel^2 exposure QE / (h c / lambda).
  const double length_mm = 2 * range_mm * std::tan(0.5 * laser.fan_rad);
  const double e_beam_w_mm2 =
      spec.laser.power_mw * 1e-3 / (length_mm * std::sqrt(2 * std::numbers::pi) * std::max(sigma_sheet_mm, 1e-6));
  // The magnification of the point at depth z through the principal distance b of the camera model
  // (b = f d / (d - f) focused at d, DESIGN.md "Optics"; b = f for a pinhole): m = b / z, which is
  // f / (d - f) where the point is in focus.
  const double z_mm = (cam.T_cam_from_rig * p).z();
  const double m = z_mm > 0 ? b_mm / z_mm : 0.0;
  const double e_image_w_mm2 =
      spec.reflectance * e_beam_w_mm2 * cos_inc / (4 * sc.f_number * sc.f_number * (1 + m) * (1 + m));
  const double photon_j = kPlanck_Js * kLight_m_s / (spec.laser.wavelength_nm * 1e-9);
  const double pixel_mm2 = (pixel_um * 1e-3) * (pixel_um * 1e-3);
  prof.peak_e = e_image_w_mm2 * pixel_mm2 * spec.exposure_us * 1e-6 * sc.qe / photon_j *
                (sigma_geom_px / prof.sigma_px);
  return prof;
}

RowWindow row_window(const ColumnProfile& p, const CameraModel& cam) {
  const int half = std::min(kMaxHalfWindow, static_cast<int>(std::ceil(4 * p.sigma_px)) + 3);
  const int centre = static_cast<int>(std::lround(p.v_px));
  const int lo = std::max(cam.roi_first, centre - half);
  const int hi = std::min(cam.roi_first + cam.roi_count - 1, centre + half);
  return RowWindow{lo, std::max(0, hi - lo + 1)};
}

double poisson_deviate(double mu, std::uint64_t key, std::uint64_t index) {
  if (!(mu > 0)) return 0;
  if (mu >= 32) return std::max(0.0, std::round(mu + std::sqrt(mu) * normal_deviate(key, index)));
  // Inversion by products of uniforms (Knuth): the count of uniforms whose product stays above e^-mu.
  std::uint64_t s = mix64(key + index * kGoldenGamma);
  const double limit = std::exp(-mu);
  double prod = 1;
  int k = -1;
  do {
    s += kGoldenGamma;
    prod *= (static_cast<double>(mix64(s) >> 11) + 0.5) * 0x1.0p-53;
    ++k;
  } while (prod > limit);
  return k;
}

std::uint64_t stripe_noise_key(std::uint64_t seed) {
  // Stream 16: past the noise table's streams (noise.hpp kNoiseStreams), so the image's draws are
  // independent of every effect's.
  return stream_key(seed, 0, static_cast<NoiseStream>(16));
}

namespace {
// The sensor's largest digital number, 2^bits - 1: a full well reads it.
double full_scale_dn(const StripeCamera& sensor) { return std::ldexp(1.0, sensor.bit_depth) - 1; }
}  // namespace

void render_column(const ColumnProfile& p, const StripeCamera& sensor, const RowWindow& w, std::uint64_t key,
                   std::uint64_t point, std::span<double> out, std::span<const double> gain) {
  const std::uint64_t key_shot = mix64(key ^ 0x5EED5407ULL), key_read = mix64(key ^ 0x8EAD0015EULL);
  const double full_scale = full_scale_dn(sensor);
  const double dn_per_e = full_scale / sensor.full_well_e;
  const double amp = p.peak_e * std::sqrt(2 * std::numbers::pi) * p.sigma_px;  // the profile's integral
  for (int j = 0; j < w.count; ++j) {
    const double row = w.first + j;
    double signal_e = amp * (phi((row + 0.5 - p.v_px) / p.sigma_px) - phi((row - 0.5 - p.v_px) / p.sigma_px));
    if (!gain.empty()) signal_e *= gain[static_cast<std::size_t>(j)];
    const std::uint64_t index = point * kMaxWindow + static_cast<std::uint64_t>(j);
    double e = poisson_deviate(signal_e, key_shot, index) + sensor.read_noise_e * normal_deviate(key_read, index);
    e = std::clamp(e, 0.0, sensor.full_well_e);
    out[static_cast<std::size_t>(j)] = std::round(e * dn_per_e);
  }
}

void speckle_gains(const ColumnProfile& p, const RowWindow& w, std::uint64_t key, std::uint64_t point,
                   calc::SpeckleImager& imager, std::vector<double>& scratch, std::span<double> gain) {
  std::fill(gain.begin(), gain.end(), 1.0);
  if (!(p.cutoff_per_px > 0) || w.count <= 0) return;
  const calc::SpeckleGrid g = calc::speckle_grid(p.v_px, p.sigma_geom_px, p.cutoff_per_px, 0.25);
  // scratch: phases, amplitudes, the speckled and the mean intensity, n each.
  scratch.resize(4 * g.n);
  const std::span<double> all(scratch);
  const auto phase = all.subspan(0, g.n), amplitude = all.subspan(g.n, g.n), I = all.subspan(2 * g.n, g.n),
             mean = all.subspan(3 * g.n, g.n);
  // Two uniforms per sample, counter-based (noise.hpp's construction): index point * 2^21 + 2 i (+ 1).
  const std::uint64_t key_speckle = mix64(key ^ 0x5BEC1E5CULL);
  for (std::size_t i = 0; i < g.n; ++i) {
    const std::uint64_t index = (point << 21) + 2 * i;
    phase[i] = static_cast<double>(mix64(key_speckle + index * kGoldenGamma) >> 11) * 0x1.0p-53;
    amplitude[i] = static_cast<double>(mix64(key_speckle + (index + 1) * kGoldenGamma) >> 11) * 0x1.0p-53;
  }
  imager.image(g, p.v_px, p.sigma_geom_px, p.cutoff_per_px, phase, I, amplitude);
  imager.mean_intensity(g, p.v_px, p.sigma_geom_px, p.cutoff_per_px, mean);
  // Each row's pixel [row - 1/2, row + 1/2): the sums of both intensities over its samples.
  std::array<double, kMaxWindow> s_speckle{}, s_mean{};
  for (std::size_t i = 0; i < g.n; ++i) {
    const long j = std::lround(std::floor(g.x(i) + 0.5)) - w.first;
    if (j < 0 || j >= w.count) continue;
    s_speckle[static_cast<std::size_t>(j)] += I[i];
    s_mean[static_cast<std::size_t>(j)] += mean[i];
  }
  for (int j = 0; j < w.count; ++j) {
    const auto k = static_cast<std::size_t>(j);
    if (s_mean[k] > 1e-12 * g.dx) gain[k] = s_speckle[k] / s_mean[k];
  }
}

namespace {
// One observation's column as detect_lines and render_frame draw it: its profile, window and
// digital numbers (in col, the window's first w.count values). Speckle when spec.speckle.
struct ColumnWork {
  std::array<double, kMaxWindow> col{}, gain{};
  std::optional<calc::SpeckleImager> imager;
  std::vector<double> scratch;
  explicit ColumnWork(bool speckle) {
    if (speckle) imager.emplace();
  }
  RowWindow render(std::size_t i, const ColumnProfile& p, const CameraModel& cam,
                   const StripeCamera& sensor, std::uint64_t key) {
    const RowWindow w = row_window(p, cam);
    if (w.count < 3) return w;
    const auto n = static_cast<std::size_t>(w.count);
    std::span<const double> g;
    if (imager) {
      speckle_gains(p, w, key, i, *imager, scratch, std::span<double>(gain.data(), n));
      g = std::span<const double>(gain.data(), n);
    }
    render_column(p, sensor, w, key, i, std::span<double>(col.data(), n), g);
    return w;
  }
};
}  // namespace

namespace {

// ---- The 2D speckle screen (DESIGN.md "Speckle simulation") -------------------------------------
// A strip: observations of one frame and camera on neighbouring columns (each next column within
// the camera's line pitch of the last) whose line moves by at most kStripMaxJumpPx between them
// (a larger jump is a step in the part: another surface, an independent screen), at most
// kStripMaxColumns long and its screen's estimated samples within kStripMaxSamples (the strip's
// columns and row span, widened by the grid's margins, at the spacing of its narrowest line).
constexpr int kStripMaxColumns = 512;
constexpr double kStripMaxJumpPx = 2;
constexpr double kStripMaxSamples = static_cast<double>(std::size_t{1} << 21);

// Samples per pixel along each axis for a line of sigma_geom under the cut-off (cycles/px): the
// 2D grid's spacing (calc::speckle_spacing_2d, at most 1/4 px) rounded down to 1 / k px, so each
// pixel holds k x k samples. Unless exact: no finer than min(1/4 px, 1 / (2 f_c)) (DESIGN.md
// "Speckle simulation": where the speckle is below a pixel the field is sampled at its own Nyquist
// rate and each pixel's sum of |U|^2 carries the aliasing of the intensity's finest structure).
int samples_per_px(double sigma_geom_px, double cutoff_per_px, bool exact) {
  if (!(cutoff_per_px > 0)) return 1;
  double d = calc::speckle_spacing_2d(sigma_geom_px, cutoff_per_px, 0.25);
  if (!exact) d = std::max(d, std::min(0.25, 0.5 / cutoff_per_px));
  return static_cast<int>(std::ceil(1 / d - 1e-9));
}

double strip_samples(int columns, int rows, double cutoff_per_px, int k) {
  const double margin = cutoff_per_px > 0 ? 2 * 4 / cutoff_per_px : 0.0;  // speckle_grid_2d's 4 / f_c either side
  return (columns + margin) * k * ((rows + margin) * k);
}

// The strips of the observations `order` (indices into obs, sorted by frame, camera, column).
template <class Obs>
std::vector<std::vector<std::size_t>> make_strips(const Obs& obs,
                                                  const std::vector<ColumnProfile>& prof,
                                                  const std::vector<RowWindow>& win,
                                                  const std::vector<CameraModel>& cameras,
                                                  const std::vector<std::size_t>& order, bool exact) {
  std::vector<std::vector<std::size_t>> strips;
  std::vector<std::size_t> cur;
  int row_lo = 0, row_hi = 0, k = 1;
  for (std::size_t i : order) {
    if (win[i].count < 3) continue;
    const Observation& o = obs[i];
    const int c = static_cast<int>(o.uv.x());
    bool joins = false;
    if (!cur.empty()) {
      const Observation& b = obs[cur.back()];
      const int pitch = std::max(1, cameras[static_cast<std::size_t>(o.camera)].line_pitch_u_px);
      const int lo = std::min(row_lo, win[i].first), hi = std::max(row_hi, win[i].first + win[i].count - 1);
      const int kk = std::max(k, samples_per_px(prof[i].sigma_geom_px, prof[i].cutoff_per_px, exact));
      const int first_c = static_cast<int>(obs[cur.front()].uv.x());
      joins = b.frame == o.frame && b.camera == o.camera && c > static_cast<int>(b.uv.x()) &&
              c - static_cast<int>(b.uv.x()) <= pitch && std::abs(o.uv.y() - b.uv.y()) <= kStripMaxJumpPx &&
              static_cast<int>(cur.size()) < kStripMaxColumns &&
              strip_samples(c - first_c + 1, hi - lo + 1, prof[i].cutoff_per_px, kk) <= kStripMaxSamples;
      if (joins) row_lo = lo, row_hi = hi, k = kk;
    }
    if (!joins) {
      if (!cur.empty()) strips.push_back(std::move(cur));
      cur.clear();
      row_lo = win[i].first, row_hi = win[i].first + win[i].count - 1;
      k = samples_per_px(prof[i].sigma_geom_px, prof[i].cutoff_per_px, exact);
    }
    cur.push_back(i);
  }
  if (!cur.empty()) strips.push_back(std::move(cur));
  return strips;
}

// One thread's workspace for a strip's screen.
struct Screen2D {
  calc::SpeckleImager2D imager;
  std::vector<double> A, phase, amplitude, I, M, v_of_x, sigma_of_x, light_of_x;
  std::vector<double> gains;  // kMaxWindow per member
  std::array<double, kMaxWindow> col{};
};

// The gains of a strip's members (gains[m * kMaxWindow + j], row j of member m's window): one 2D
// screen under the line as the strip's profiles draw it (centre, sigma_geom and light per column,
// linear between the columns' centres, none beyond the strip's ends), the speckled over the mean
// intensity, each summed over the pixel's k x k samples. The uniforms: noise.hpp's counter-based
// construction on the key's 2D stream, index strip's first observation * 2^23 + 2 s (+1 for the
// amplitude), s < 2^22 the sample: pure functions of the scene's seed.
template <class Obs>
void strip_gains(const Obs& obs, const std::vector<ColumnProfile>& prof,
                 const std::vector<RowWindow>& win, const std::vector<std::size_t>& strip, std::uint64_t key,
                 bool exact, Screen2D& s) {
  const std::size_t n = strip.size();
  s.gains.assign(n * kMaxWindow, 1.0);
  const double fc = prof[strip.front()].cutoff_per_px;
  if (!(fc > 0)) return;
  int k = 1, row_lo = std::numeric_limits<int>::max(), row_hi = std::numeric_limits<int>::min();
  for (std::size_t i : strip) {
    k = std::max(k, samples_per_px(prof[i].sigma_geom_px, fc, exact));
    row_lo = std::min(row_lo, win[i].first);
    row_hi = std::max(row_hi, win[i].first + win[i].count - 1);
  }
  const double d = 1.0 / k;
  const double c_first = static_cast<int>(obs[strip.front()].uv.x()), c_last = static_cast<int>(obs[strip.back()].uv.x());
  calc::SpeckleGrid2D g = calc::speckle_grid_2d(c_first - 0.5, c_last + 0.5, row_lo - 0.5, row_hi + 0.5, d, fc);
  // Align the samples to the pixels: pixel (c, r) holds x in [c - 1/2, c + 1/2), the samples at
  // c - 1/2 + (i + 1/2) d.
  auto align = [d](double origin, double first_edge) {
    const double off = (first_edge + 0.5 * d - origin) / d;
    return origin + (off - std::round(off)) * d;
  };
  g.x0 = align(g.x0, c_first - 0.5);
  g.y0 = align(g.y0, row_lo - 0.5);
  // The line per grid column x: its centre, sigma_geom and light (peak_e sigma_px, e per column),
  // linear between the members' column centres, constant to the strip's outer pixel edges.
  s.v_of_x.assign(g.nx, 0), s.sigma_of_x.assign(g.nx, 1), s.light_of_x.assign(g.nx, 0);
  std::size_t m = 0;
  for (std::size_t i = 0; i < g.nx; ++i) {
    const double x = g.x(i);
    if (x < c_first - 0.5 || x >= c_last + 0.5) continue;
    while (m + 1 < n && obs[strip[m + 1]].uv.x() <= x) ++m;
    const ColumnProfile& a = prof[strip[m]];
    const ColumnProfile& b = prof[strip[std::min(m + 1, n - 1)]];
    const double xa = static_cast<int>(obs[strip[m]].uv.x()), xb = static_cast<int>(obs[strip[std::min(m + 1, n - 1)]].uv.x());
    const double t = xb > xa ? std::clamp((x - xa) / (xb - xa), 0.0, 1.0) : 0.0;
    s.v_of_x[i] = a.v_px + t * (b.v_px - a.v_px);
    s.sigma_of_x[i] = a.sigma_geom_px + t * (b.sigma_geom_px - a.sigma_geom_px);
    const double la = a.peak_e > 0 ? a.peak_e * a.sigma_px : 1, lb = b.peak_e > 0 ? b.peak_e * b.sigma_px : 1;
    s.light_of_x[i] = la + t * (lb - la);
  }
  const std::size_t N = g.size();
  s.A.resize(N), s.phase.resize(N), s.amplitude.resize(N), s.I.resize(N), s.M.resize(N);
  for (std::size_t j = 0; j < g.ny; ++j) {
    const double y = g.y(j);
    for (std::size_t i = 0; i < g.nx; ++i) {
      const double z = (y - s.v_of_x[i]) / s.sigma_of_x[i];
      s.A[j * g.nx + i] = s.light_of_x[i] / s.sigma_of_x[i] * std::exp(-0.5 * z * z);
    }
  }
  const std::uint64_t key_speckle = mix64(key ^ 0x5BEC2D5CULL);
  const std::uint64_t base = static_cast<std::uint64_t>(strip.front()) << 23;
  for (std::size_t q = 0; q < N; ++q) {
    const std::uint64_t index = base + 2 * q;
    s.phase[q] = static_cast<double>(mix64(key_speckle + index * kGoldenGamma) >> 11) * 0x1.0p-53;
    s.amplitude[q] = static_cast<double>(mix64(key_speckle + (index + 1) * kGoldenGamma) >> 11) * 0x1.0p-53;
  }
  s.imager.image(g, s.A, fc, s.phase, s.amplitude, s.I);
  s.imager.mean_intensity(g, s.A, fc, s.M);
  for (std::size_t mm = 0; mm < n; ++mm) {
    const std::size_t o = strip[mm];
    const auto i0 = static_cast<std::size_t>(std::lround((static_cast<int>(obs[o].uv.x()) - 0.5 + 0.5 * d - g.x0) / d));
    for (int r = 0; r < win[o].count; ++r) {
      const auto j0 =
          static_cast<std::size_t>(std::lround((win[o].first + r - 0.5 + 0.5 * d - g.y0) / d));
      double si = 0, sm = 0;
      for (std::size_t jj = j0; jj < j0 + static_cast<std::size_t>(k); ++jj)
        for (std::size_t ii = i0; ii < i0 + static_cast<std::size_t>(k); ++ii) {
          si += s.I[jj * g.nx + ii];
          sm += s.M[jj * g.nx + ii];
        }
      if (sm > 1e-300) s.gains[mm * kMaxWindow + static_cast<std::size_t>(r)] = si / sm;
    }
  }
}

// Renders the observations `subset` (indices into obs) with the 2D screen: profiles, windows,
// strips, each strip's gains, then each column as render_column draws it; f(i, p, w, col) per
// rendered observation (concurrently from several threads when parallel).
template <class F>
void render_2d(const ScanResult& ideal, const std::vector<CameraModel>& cameras, const LaserModel& laser,
               const Trajectory& trajectory, const Simulator& simulator, const StripeSpec& spec, std::uint64_t key,
               std::vector<std::size_t> subset, bool parallel, F&& f) {
  const auto& obs = ideal.observations;
  std::vector<ColumnProfile> prof(obs.size());
  std::vector<RowWindow> win(obs.size());
  auto profile = [&](std::size_t a, std::size_t b) {
    for (std::size_t q = a; q < b; ++q) {
      const std::size_t i = subset[q];
      prof[i] = column_profile(obs[i], cameras, laser, trajectory, simulator, spec);
      win[i] = row_window(prof[i], cameras[static_cast<std::size_t>(obs[i].camera)]);
    }
  };
  if (parallel)
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, subset.size(), 1024),
                      [&](const auto& r) { profile(r.begin(), r.end()); });
  else
    profile(0, subset.size());
  std::sort(subset.begin(), subset.end(), [&](std::size_t a, std::size_t b) {
    const Observation &x = obs[a], &y = obs[b];
    if (x.frame != y.frame) return x.frame < y.frame;
    if (x.camera != y.camera) return x.camera < y.camera;
    if (x.uv.x() != y.uv.x()) return x.uv.x() < y.uv.x();
    return a < b;
  });
  const auto strips = make_strips(obs, prof, win, cameras, subset, spec.speckle_exact_grid);
  tbb::enumerable_thread_specific<Screen2D> screens;
  auto run = [&](std::size_t a, std::size_t b) {
    Screen2D& s = screens.local();
    for (std::size_t t = a; t < b; ++t) {
      const auto& strip = strips[t];
      strip_gains(obs, prof, win, strip, key, spec.speckle_exact_grid, s);
      for (std::size_t m = 0; m < strip.size(); ++m) {
        const std::size_t i = strip[m];
        const auto cnt = static_cast<std::size_t>(win[i].count);
        const auto cam = static_cast<std::size_t>(obs[i].camera);
        render_column(prof[i], spec.cameras[cam], win[i], key, i, std::span<double>(s.col.data(), cnt),
                      std::span<const double>(s.gains.data() + m * kMaxWindow, cnt));
        f(i, prof[i], win[i], std::span<const double>(s.col.data(), cnt));
      }
    }
  };
  if (parallel)
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, strips.size(), 1),
                      [&](const auto& r) { run(r.begin(), r.end()); });
  else
    run(0, strips.size());
}

}  // namespace

FrameImage render_frame(const ScanResult& ideal, const std::vector<CameraModel>& cameras, const LaserModel& laser,
                        const Trajectory& trajectory, const Simulator& simulator, const StripeSpec& spec,
                        std::uint64_t seed, int frame, int camera) {
  const CameraModel& cam = cameras[static_cast<std::size_t>(camera)];
  const StripeCamera& sensor = spec.cameras[static_cast<std::size_t>(camera)];
  FrameImage img;
  img.width = cam.K.hres;
  img.height = cam.K.vres;
  // A sensor of more than 16 bits: its numbers shifted to the 16 most significant (PNG's widest).
  const int shift = std::max(0, sensor.bit_depth - 16);
  img.bit_depth = sensor.bit_depth - shift;
  img.dn.assign(static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.height), 0);
  const std::uint64_t key = stripe_noise_key(seed);
  const auto& obs = ideal.observations;
  auto place = [&](int c, const RowWindow& w, std::span<const double> col) {
    for (int j = 0; j < w.count; ++j) {
      const int r = w.first + j;
      if (r < 0 || r >= img.height) continue;
      std::uint16_t& px = img.dn[static_cast<std::size_t>(r) * static_cast<std::size_t>(img.width) + static_cast<std::size_t>(c)];
      const auto dn = static_cast<std::uint32_t>(col[static_cast<std::size_t>(j)]) >> shift;
      px = std::max(px, static_cast<std::uint16_t>(dn));
    }
  };
  if (spec.speckle && spec.speckle_model == SpeckleModel::screen_2d) {
    std::vector<std::size_t> subset;
    for (std::size_t i = 0; i < obs.size(); ++i) {
      const int c = static_cast<int>(obs[i].uv.x());
      if (obs[i].frame == frame && obs[i].camera == camera && c >= 0 && c < img.width) subset.push_back(i);
    }
    render_2d(ideal, cameras, laser, trajectory, simulator, spec, key, std::move(subset), false,
              [&](std::size_t i, const ColumnProfile&, const RowWindow& w, std::span<const double> col) {
                place(static_cast<int>(obs[i].uv.x()), w, col);
              });
    return img;
  }
  ColumnWork work(spec.speckle);
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const Observation& o = obs[i];
    if (o.frame != frame || o.camera != camera) continue;
    const int c = static_cast<int>(o.uv.x());
    if (c < 0 || c >= img.width) continue;
    const ColumnProfile p = column_profile(o, cameras, laser, trajectory, simulator, spec);
    const RowWindow w = work.render(i, p, cam, sensor, key);
    if (w.count < 3) continue;
    for (int j = 0; j < w.count; ++j) {
      const int r = w.first + j;
      if (r < 0 || r >= img.height) continue;
      std::uint16_t& px = img.dn[static_cast<std::size_t>(r) * static_cast<std::size_t>(img.width) + static_cast<std::size_t>(c)];
      const auto dn = static_cast<std::uint32_t>(work.col[static_cast<std::size_t>(j)]) >> shift;
      px = std::max(px, static_cast<std::uint16_t>(dn));
    }
  }
  return img;
}

std::vector<double> detect_lines(const ScanResult& ideal, const std::vector<CameraModel>& cameras,
                                 const LaserModel& laser, const Trajectory& trajectory, const Simulator& simulator,
                                 const StripeSpec& spec, calc::PeakDetector detector, std::uint64_t seed,
                                 LineDiagnostics* diagnostics) {
  const auto& obs = ideal.observations;
  std::vector<double> v(obs.size(), std::numeric_limits<double>::quiet_NaN());
  // Per observation: the line's sigma (NaN: not rendered) and whether a pixel reached full scale.
  std::vector<float> sigma_px;
  std::vector<std::uint8_t> saturated;
  if (diagnostics) {
    sigma_px.assign(obs.size(), std::numeric_limits<float>::quiet_NaN());
    saturated.assign(obs.size(), 0);
  }
  const std::uint64_t key = stripe_noise_key(seed);
  auto detect = [&](std::size_t i, const ColumnProfile& p, const RowWindow& w, std::span<const double> col) {
    const auto cam = static_cast<std::size_t>(obs[i].camera);
    if (diagnostics) {
      sigma_px[i] = static_cast<float>(p.sigma_px);
      saturated[i] = *std::max_element(col.begin(), col.end()) >= full_scale_dn(spec.cameras[cam]);
    }
    calc::PeakOptions po;
    po.zero_smooth_half_width = static_cast<int>(std::lround(0.5 * p.sigma_px));
    if (const auto c = calc::detect_peak(detector, col, po)) v[i] = w.first + *c;
  };
  if (spec.speckle && spec.speckle_model == SpeckleModel::screen_2d) {
    std::vector<std::size_t> all(obs.size());
    for (std::size_t i = 0; i < obs.size(); ++i) all[i] = i;
    render_2d(ideal, cameras, laser, trajectory, simulator, spec, key, std::move(all), true, detect);
  } else
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, obs.size(), 1024), [&](const auto& r) {
    ColumnWork work(spec.speckle);
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const Observation& o = obs[i];
      const ColumnProfile p = column_profile(o, cameras, laser, trajectory, simulator, spec);
      const auto cam = static_cast<std::size_t>(o.camera);
      const RowWindow w = work.render(i, p, cameras[cam], spec.cameras[cam], key);
      if (w.count < 3) continue;
      const std::span<const double> col(work.col.data(), static_cast<std::size_t>(w.count));
      if (diagnostics) {
        sigma_px[i] = static_cast<float>(p.sigma_px);
        saturated[i] = *std::max_element(col.begin(), col.end()) >= full_scale_dn(spec.cameras[cam]);
      }
      const calc::PeakOptions po = calc::peak_options_for_line(p.sigma_px);
      if (const auto c = calc::detect_peak(detector, col, po)) v[i] = w.first + *c;
    }
  });
  if (diagnostics) {
    LineDiagnostics d;
    std::vector<float> rendered;
    rendered.reserve(obs.size());
    for (std::size_t i = 0; i < obs.size(); ++i)
      if (!std::isnan(sigma_px[i])) rendered.push_back(sigma_px[i]), d.saturated += saturated[i];
    d.columns = rendered.size();
    if (!rendered.empty()) {
      const auto mid = rendered.begin() + static_cast<std::ptrdiff_t>(rendered.size() / 2);
      std::nth_element(rendered.begin(), mid, rendered.end());
      d.sigma_median_px = *mid;
    }
    *diagnostics = d;
  }
  return v;
}

void measure_range_detected(const Simulator& simulator, const ScanResult& ideal, const std::vector<CameraModel>& cameras,
                            const LaserModel& laser, const Trajectory& trajectory, const NoiseSpec& noise,
                            std::uint64_t seed, const std::vector<double>& v_detected, std::size_t first,
                            std::size_t last, MeasuredPoint* out) {
  NoiseSpec frame_only = noise;
  frame_only.laser_sigma_px = 0;
  simulator.measure_range(ideal, cameras, laser, trajectory, frame_only, seed, first, last, out);
  const Eigen::Isometry3d T_table_from_part = simulator.T_table_from_part(), T_part_from_table = T_table_from_part.inverse();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(first, last, 4096), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      if (std::isnan(v_detected[i])) continue;
      const Observation& o = ideal.observations[i];
      const CameraModel& cam = cameras[static_cast<std::size_t>(o.camera)];
      MeasuredPoint& mp = out[i - first];
      const Eigen::Isometry3d& T_rig_from_table = trajectory.frames[static_cast<std::size_t>(o.frame)].T_rig_from_table;
      // The frame offset measure_range added: the measured point less its own triangulation.
      const auto reported = triangulate(cam, laser, mp.uv);
      if (!reported) continue;
      const Eigen::Vector3d offset = T_rig_from_table * (T_table_from_part * mp.part_mm) - *reported;
      Eigen::Vector2d uv(o.uv.x(), v_detected[i]);
      if (cam.v_step_px > 0) uv.y() = std::round(uv.y() / cam.v_step_px) * cam.v_step_px;
      const auto p = triangulate(cam, laser, uv);
      if (!p) continue;
      mp.uv = uv;
      mp.part_mm = T_part_from_table * (T_rig_from_table.inverse() * (*p + offset));
    }
  });
}

std::vector<double> peak_errors_px(const ScanResult& ideal, const std::vector<double>& v_detected) {
  std::vector<double> e(v_detected.size());
  for (std::size_t i = 0; i < e.size(); ++i) e[i] = v_detected[i] - ideal.observations[i].uv.y();
  return e;
}

PeakErrorStats peak_error_stats(const std::vector<double>& errors_px) {
  PeakErrorStats s;
  std::vector<double> a;
  a.reserve(errors_px.size());
  double sum = 0;
  for (double e : errors_px) {
    if (std::isnan(e)) {
      ++s.missed;
      continue;
    }
    a.push_back(std::abs(e));
    sum += e;
  }
  s.detected = a.size();
  if (a.empty()) return s;
  s.mean_px = sum / static_cast<double>(a.size());
  // Nearest rank, as the scan's Quantiles.
  auto rank = [&](double q) {
    const std::size_t k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(a.size()))) - 1;
    std::nth_element(a.begin(), a.begin() + static_cast<std::ptrdiff_t>(k), a.end());
    return a[k];
  };
  s.median_abs_px = rank(0.5);
  s.p95_abs_px = rank(0.95);
  return s;
}

}  // namespace lts::sim
