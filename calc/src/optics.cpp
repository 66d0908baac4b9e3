// The focused thin lens (DESIGN.md "Optics and sensor physics beyond the pinhole"). See optics.hpp.
#include "lts/calc/optics.hpp"

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace lts::calc {

// Gaussian lens equation 1/f = 1/d + 1/b (Hecht 5.2.3) solved for b.
// (As f / (1 - f / d): f d would overflow for a huge but finite d.)
double image_distance_mm(double f_mm, double d_mm) { return f_mm / (1.0 - f_mm / d_mm); }

// m = b / d = f / (d - f) (Hecht 5.2.3, transverse magnification of the thin lens).
double magnification(double f_mm, double d_mm) { return f_mm / (d_mm - f_mm); }

// Smith, Modern Optical Engineering, working F-number: N_w = N (1 + m) for a pupil magnification of 1.
double working_f_number(double f_number, double magnification) {
  if (!std::isfinite(f_number) || f_number <= 0)
    throw std::invalid_argument("f_number: must be a finite positive number (the lens' F-number)");
  if (!std::isfinite(magnification) || magnification < 0)
    throw std::invalid_argument("magnification: must be a finite number >= 0 (f / (focus distance - f))");
  return f_number * (1.0 + magnification);
}

// cov = s / m = s (d - f) / f, so d = f + f cov / s.
double standoff_for_field_mm(double cov_mm, double sensor_mm, double f_mm) {
  return f_mm + f_mm * (cov_mm / sensor_mm);
}

double footprint_mm(double pitch_mm, double f_mm, double d_mm) { return pitch_mm * (d_mm - f_mm) / f_mm; }

// Hecht 5.7.7 / Smith 6.8: the object distances whose blur circle is c, d f^2 / (f^2 +- N c (d - f)),
// written as d / (1 +- N c (d - f) / f^2) so a huge d does not overflow in d f^2.
double dof_near_mm(double d_mm, double f_mm, double f_number, double coc_mm) {
  return d_mm / (1.0 + f_number * coc_mm * ((d_mm - f_mm) / (f_mm * f_mm)));
}

double dof_far_mm(double d_mm, double f_mm, double f_number, double coc_mm) {
  const double den = 1.0 - f_number * coc_mm * ((d_mm - f_mm) / (f_mm * f_mm));
  if (!(den > 0)) return std::numeric_limits<double>::infinity();
  return d_mm / den;
}

// Similar triangles behind the lens: aperture A = f / N converging to b(z) = f z / (z - f); the
// sensor at b(d) cuts the cone in a circle of A |b(z) - b(d)| / b(z) = (f/N) f |z - d| / (z (d - f)).
double blur_circle_mm(double z_mm, double d_mm, double f_mm, double f_number) {
  return f_mm * f_mm * std::abs(z_mm - d_mm) / (f_number * z_mm * (d_mm - f_mm));
}

// Scheimpflug condition (Smith 3.4): tan(theta_image) = m tan(theta_object), both tilts measured
// from the plane normal to the axis; the laser plane's tilt from that normal is 90 deg - beta.
double scheimpflug_tilt_deg(double m, double beta_deg) {
  constexpr double kDeg = std::numbers::pi / 180.0;
  return std::atan(m / std::tan(beta_deg * kDeg)) / kDeg;
}

}  // namespace lts::calc
