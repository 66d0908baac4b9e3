// The stripe's height noise from physics (stripe_noise.hpp; DESIGN.md "Stripe noise from physics").
#include "lts/calc/stripe_noise.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "lts/calc/optics.hpp"
#include "lts/calc/sensor.hpp"

namespace lts::calc {
namespace {

constexpr double kPi = std::numbers::pi;

[[noreturn]] void bad(const std::string& name, const std::string& what) {
  throw std::invalid_argument(name + " " + what);
}
double positive(double v, const char* name) {
  if (!std::isfinite(v) || v <= 0) bad(name, "must be a finite positive number");
  return v;
}

}  // namespace

double speckle_sin_u_obs(double f_mm, double f_number, double distance_mm) {
  positive(f_mm, "f_mm");
  positive(f_number, "f_number");
  positive(distance_mm, "distance_mm");
  const double s = (f_mm / f_number) / (2.0 * distance_mm);
  if (s >= 1) bad("f_number", "gives an aperture wider than the distance to the point (sin u_obs >= 1)");
  return s;
}

double speckle_sigma_lateral_mm(double wavelength_nm, double sin_u_obs, double contrast) {
  positive(wavelength_nm, "wavelength_nm");
  if (!std::isfinite(sin_u_obs) || sin_u_obs <= 0 || sin_u_obs > 1) bad("sin_u_obs", "must be in (0, 1]");
  if (!std::isfinite(contrast) || contrast < 0) bad("speckle_contrast", "must be a finite number >= 0");
  // Dorsch et al. 1994: the centroid's uncertainty perpendicular to the observation.
  return contrast * wavelength_nm * 1e-6 / (2.0 * kPi * sin_u_obs);
}

double speckle_sigma_z_mm(double wavelength_nm, double sin_u_obs, double theta_rad, double contrast) {
  if (!std::isfinite(theta_rad) || theta_rad <= 0 || theta_rad >= kPi)
    bad("theta", "(the triangulation angle) must be in (0, 180) deg");
  return speckle_sigma_lateral_mm(wavelength_nm, sin_u_obs, contrast) / std::sin(theta_rad);
}

double line_width_at_mm(double w0_mm, const std::vector<std::pair<double, double>>& table, double distance_mm) {
  if (table.empty()) return positive(w0_mm, "line_width_mm");
  for (std::size_t i = 0; i < table.size(); ++i) {
    positive(table[i].second, "line_width_vs_distance width");
    if (i > 0 && !(table[i].first > table[i - 1].first)) bad("line_width_vs_distance", "distances must ascend");
  }
  if (distance_mm <= table.front().first) return table.front().second;
  if (distance_mm >= table.back().first) return table.back().second;
  const auto hi = std::upper_bound(table.begin(), table.end(), distance_mm,
                                   [](double d, const std::pair<double, double>& e) { return d < e.first; });
  const auto lo = hi - 1;
  const double t = (distance_mm - lo->first) / (hi->first - lo->first);
  return lo->second + t * (hi->second - lo->second);
}

double line_width_seen_mm(double width_mm, double theta_rad, double incidence_rad) {
  positive(width_mm, "line_width_mm");
  if (!std::isfinite(incidence_rad) || std::abs(incidence_rad) >= kPi / 2) bad("incidence", "must be within (-90, 90) deg");
  return width_mm * std::abs(std::cos(theta_rad + incidence_rad)) / std::cos(incidence_rad);
}

double diffraction_sigma_px(double wavelength_nm, double working_f_number, double pixel_um) {
  positive(wavelength_nm, "wavelength_nm");
  positive(working_f_number, "f_number");
  positive(pixel_um, "pixel_um");
  // Zhang, Zerubia and Olivo-Marin 2007: sigma = 0.21 lambda / NA, NA = 1 / (2 N_w) on the image side.
  return kAiryGaussSigmaPerLambdaN * wavelength_nm * 1e-3 * working_f_number / pixel_um;
}

double diffraction_width_px(double wavelength_nm, double working_f_number, double pixel_um) {
  return 4 * diffraction_sigma_px(wavelength_nm, working_f_number, pixel_um);  // 1/e^2 full width of a Gaussian
}

double line_width_on_sensor_px(double geometric_px, double diffraction_px, double defocus_px) {
  if (!std::isfinite(geometric_px) || geometric_px < 0) bad("geometric_px", "must be a finite number >= 0");
  if (!std::isfinite(diffraction_px) || diffraction_px < 0) bad("diffraction_px", "must be a finite number >= 0");
  if (!std::isfinite(defocus_px) || defocus_px < 0) bad("defocus_px", "must be a finite number >= 0");
  const double blur2 = diffraction_px * diffraction_px + defocus_px * defocus_px;
  return std::max(kMinLineWidthPx, std::sqrt(geometric_px * geometric_px + blur2));
}

// peak_sigma_v_px, peak_bias_px, peak_bias_rms_px, peak_noise_sigma_px: peak_sigma.cpp.

double peak_sigma_v_crb_px(double line_width_px, double snr) {
  positive(line_width_px, "line_width_px");
  positive(snr, "snr");
  const double s = line_width_px / 4.0;
  // Fisher information A^2 / sigma_n^2 * integral (x / s^2)^2 exp(-x^2 / s^2) dx = snr^2 sqrt(pi) / (2 s).
  return std::sqrt(2.0 * s / std::sqrt(kPi)) / snr;
}

double peak_sigma_z_mm(double sigma_v_px, double ps_v_mm, double beta_rad) {
  if (!std::isfinite(sigma_v_px) || sigma_v_px < 0) bad("sigma_v_px", "must be a finite number >= 0");
  positive(ps_v_mm, "ps_v_mm");
  if (!std::isfinite(beta_rad) || beta_rad <= 0 || beta_rad > kPi / 2) bad("beta", "must be in (0, 90] deg");
  return sigma_v_px * ps_v_mm / std::sin(beta_rad);
}

double snr_from_light_budget(const WellFillBudget& b) {
  positive(b.full_well_e, "full_well_e");
  if (!std::isfinite(b.read_noise_e) || b.read_noise_e < 0) bad("read_noise_e", "must be a finite number >= 0");
  if (!std::isfinite(b.fill) || b.fill <= 0 || b.fill > 1) bad("fill", "must be in (0, 1]");
  const double s = b.fill * b.full_well_e;
  return s / std::sqrt(s + b.read_noise_e * b.read_noise_e);
}

PeakNoise peak_noise_from_light_budget(const WellFillBudget& b) {
  (void)snr_from_light_budget(b);  // its checks, naming the budget's inputs
  return peak_noise_from_electrons(b.fill * b.full_well_e, b.read_noise_e);
}

std::string_view to_string(BindingLimit b) {
  switch (b) {
    case BindingLimit::pixel: return "pixel";
    case BindingLimit::peak: return "peak";
    case BindingLimit::speckle: return "speckle";
  }
  return "pixel";
}

BindingLimit binding_limit(double pixel_ps_z_mm, double peak_sigma_z_mm, double speckle_sigma_z_mm) {
  BindingLimit b = BindingLimit::pixel;
  double m = pixel_ps_z_mm;
  if (peak_sigma_z_mm > m) b = BindingLimit::peak, m = peak_sigma_z_mm;
  if (speckle_sigma_z_mm > m) b = BindingLimit::speckle;
  return b;
}

WorkingPointNoise working_point_noise(const WorkingPointNoiseInputs& in) {
  WorkingPointNoise r;
  r.pixel_ps_z_mm = in.ps_z_mm;
  const double beta = in.beta_deg * kPi / 180.0;
  if (in.wavelength_nm && in.f_number) {
    r.sin_u_obs = speckle_sin_u_obs(in.f_mm, *in.f_number, in.d_mm);
    r.speckle_sigma_z_mm = speckle_sigma_z_mm(*in.wavelength_nm, *r.sin_u_obs, beta, in.speckle_contrast);
  }
  if (in.line_width_mm) {
    // The lens' blur (diffraction) in the pixels of ps_v, when the pixel and N are known.
    double blur_px = 0;
    if (in.pixel_um && in.f_number) {
      // On the sensor the Airy pattern is the image-side cone's: N_w = N (1 + m), m at the focus.
      const double focus_mm = in.focus_mm.value_or(in.d_mm);
      if (!(focus_mm > positive(in.f_mm, "f_mm")) || !std::isfinite(focus_mm))
        bad(in.focus_mm ? "focus_mm" : "d_mm", "must be a finite distance beyond the focal length (no real image)");
      r.blur_working_f_number = working_f_number(*in.f_number, magnification(in.f_mm, focus_mm));
      blur_px = diffraction_width_px(in.wavelength_nm.value_or(kDefaultLaserWavelengthNm), *r.blur_working_f_number,
                                     *in.pixel_um);
      r.blur_width_px = blur_px;
    }
    r.geometric_line_width_px = line_width_seen_mm(*in.line_width_mm, beta) / positive(in.ps_v_mm, "ps_v_mm");
    r.line_width_px = line_width_on_sensor_px(*r.geometric_line_width_px, blur_px);
    const PeakNoise noise{in.snr, in.shot_fraction};
    r.peak_sigma_v_px = peak_sigma_v_px(in.detector, *r.line_width_px, noise);
    r.peak_sigma_z_mm = peak_sigma_z_mm(*r.peak_sigma_v_px, in.ps_v_mm, beta);
    // The best width: a grid search over the geometric width (89 widths, each seen with the blur;
    // the curve has one minimum between the bias' fall and the noise's rise, DESIGN.md "Stripe
    // noise from physics"); seen width = w cos(beta) on a flat part at the working point, so the
    // width at the part is w_px ps_v / cos(beta).
    double best_g = kBestLineWidthMinPx, best_sv = peak_sigma_v_px(in.detector, line_width_on_sensor_px(best_g, blur_px), noise);
    for (double g = kBestLineWidthMinPx + kBestLineWidthStepPx; g <= kBestLineWidthMaxPx + 1e-9; g += kBestLineWidthStepPx) {
      const double sv = peak_sigma_v_px(in.detector, line_width_on_sensor_px(g, blur_px), noise);
      if (sv < best_sv) best_g = g, best_sv = sv;
    }
    r.best_line_width_px = line_width_on_sensor_px(best_g, blur_px);
    r.best_peak_sigma_v_px = best_sv;
    r.best_peak_sigma_z_mm = peak_sigma_z_mm(best_sv, in.ps_v_mm, beta);
    r.best_line_width_mm = best_g * in.ps_v_mm / line_width_seen_mm(1.0, beta);
  }
  const double peak = r.peak_sigma_z_mm.value_or(0), speckle = r.speckle_sigma_z_mm.value_or(0);
  r.binding = binding_limit(in.ps_z_mm, peak, speckle);
  r.sigma_z_mm = std::max(peak, speckle);
  return r;
}

}  // namespace lts::calc
