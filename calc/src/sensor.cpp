// Colour sensors, rolling shutter and the light budget (DESIGN.md "Optics and sensor physics
// beyond the pinhole"). See sensor.hpp.
#include "lts/calc/sensor.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "lts/calc/optics.hpp"

namespace lts::calc {
namespace {

constexpr double kPi = std::numbers::pi;

void require(bool ok, const char* field, const char* what) {
  if (!ok) throw DesignError(field, std::string(field) + " must be " + what);
}

}  // namespace

// The CFA dyes' passbands (sensor.hpp): blue < 490 nm <= green < 580 nm <= red.
BayerChannel bayer_channel_for_nm(double wavelength_nm) {
  if (wavelength_nm < 490) return BayerChannel::blue;
  if (wavelength_nm < 580) return BayerChannel::green;
  return BayerChannel::red;
}

std::string_view to_string(BayerChannel c) {
  switch (c) {
    case BayerChannel::red: return "red";
    case BayerChannel::green: return "green";
    case BayerChannel::blue: return "blue";
  }
  return "red";
}

// Bayer (US 3,971,065): red and blue every second pixel in both directions; green the
// checkerboard, which a per-column peak detector samples every second row of each column.
LinePitch line_pitch(bool bayer, double wavelength_nm) {
  if (!bayer) return {1, 1};
  if (bayer_channel_for_nm(wavelength_nm) == BayerChannel::green) return {1, 2};
  return {2, 2};
}

double rolling_skew_mm(double speed_mm_s, double row_time_us, int rows) {
  return speed_mm_s * row_time_us * 1e-6 * rows;
}

LightBudget light_budget(const LightBudgetInput& in) {
  require(in.laser_power_mw > 0, "laser_power_mw", "positive");
  require(in.fan_deg > 0 && in.fan_deg < 180, "fan_deg", "in (0, 180)");
  require(in.laser_distance_mm > 0, "laser_distance_mm", "positive");
  require(in.line_width_mm > 0, "line_width_mm", "positive");
  require(in.wavelength_nm > 0, "wavelength_nm", "positive");
  require(in.reflectance > 0 && in.reflectance <= 1, "reflectance", "in (0, 1]");
  require(in.transmission > 0 && in.transmission <= 1, "transmission", "in (0, 1]");
  require(in.f_number > 0, "f_number", "positive");
  require(in.magnification >= 0, "magnification", ">= 0");
  require(in.pixel_um > 0, "pixel_um", "positive");
  require(in.quantum_efficiency > 0 && in.quantum_efficiency <= 1, "quantum_efficiency", "in (0, 1]");
  require(in.full_well_e > 0, "full_well_e", "positive");
  require(in.well_fill > 0 && in.well_fill <= 1, "well_fill", "in (0, 1]");
  LightBudget b;
  // The fan spreads the power uniformly over the line's length 2 h tan(fan / 2) (a Powell-lens
  // line generator); across the line the profile is Gaussian with 1/e^2 full width w, whose
  // peak is (P / length) * sqrt(8 / pi) / w (the Gaussian beam profile I0 exp(-2 y^2 / r^2),
  // r = w / 2, integrates to I0 r sqrt(pi / 2); Saleh & Teich, Fundamentals of Photonics, ch. 3).
  b.line_length_mm = 2.0 * in.laser_distance_mm * std::tan(0.5 * in.fan_deg * kPi / 180.0);
  const double power_w = in.laser_power_mw * 1e-3;
  const double per_length_w_m = power_w / (b.line_length_mm * 1e-3);
  b.irradiance_w_m2 = per_length_w_m * std::sqrt(8.0 / kPi) / (in.line_width_mm * 1e-3);
  // A Lambertian surface of reflectance rho under irradiance E has radiance rho E / pi.
  b.radiance_w_m2_sr = in.reflectance * b.irradiance_w_m2 / kPi;
  // The camera equation on axis (working F-number N (1 + m); cos^4 falloff ignored):
  // E_image = pi L T / (4 N^2 (1 + m)^2) (W. J. Smith, Modern Optical Engineering, radiometry of
  // images; EMVA 1288 Release 4.0 uses the same relation for its irradiance).
  const double nw = working_f_number(in.f_number, in.magnification);  // optics.hpp, N (1 + m)
  b.image_irradiance_w_m2 = kPi * b.radiance_w_m2_sr * in.transmission / (4.0 * nw * nw);
  // Electrons: photons on the pixel area A times the QE (EMVA 1288: mu_e = eta mu_p,
  // mu_p = A E t / (h c / lambda)).
  const double area_m2 = (in.pixel_um * 1e-6) * (in.pixel_um * 1e-6);
  const double photon_j = kPlanckJs * kLightSpeedMS / (in.wavelength_nm * 1e-9);
  b.electrons_per_s = in.quantum_efficiency * b.image_irradiance_w_m2 * area_m2 / photon_j;
  b.exposure_us = in.well_fill * in.full_well_e / b.electrons_per_s * 1e6;
  return b;
}

std::string_view to_string(FpsBound b) { return b == FpsBound::exposure ? "exposure" : "readout"; }

FrameRate frame_rate_with_exposure(double readout_fps_hz, double exposure_us) {
  const double by_exposure = 1e6 / exposure_us;
  if (by_exposure < readout_fps_hz) return {by_exposure, FpsBound::exposure};
  return {readout_fps_hz, FpsBound::readout};
}

double motion_blur_mm(double speed_mm_s, double exposure_us) { return speed_mm_s * exposure_us * 1e-6; }

}  // namespace lts::calc
