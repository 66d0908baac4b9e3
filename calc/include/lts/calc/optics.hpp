#pragma once
// The focused thin lens beyond the pinhole (DESIGN.md "Optics and sensor physics beyond the
// pinhole"). Pure math, no I/O. Lengths in mm; the standoff d is the distance from the lens (its
// centre of projection) to the focused target along the optical axis.
//
// Source: the Gaussian thin-lens equation 1/f = 1/d + 1/b (E. Hecht, Optics, 5th ed., sect. 5.2.3)
// and its depth of field (ibid. sect. 5.7.7; the same closed forms in W. J. Smith, Modern Optical
// Engineering, 4th ed., sect. 6.8), and the Scheimpflug condition for a tilted object plane
// (Smith sect. 3.4: tan(sensor tilt) = m tan(object tilt from the axis's normal)).

namespace lts::calc {

// The camera model's principal distance.
//   thin_lens: the lens focused at the standoff d, b = f d / (d - f) (the default);
//   pinhole:   b = f, a lens focused at infinity, the paper's printed eqs. (12)-(21).
enum class LensModel { thin_lens, pinhole };

// Thin lens: image distance b = f d / (d - f) of a target at d > f.
double image_distance_mm(double f_mm, double d_mm);
// Thin lens: lateral magnification m = b / d = f / (d - f).
double magnification(double f_mm, double d_mm);
// The working (image-side) F-number of a lens of F-number N imaging at the magnification m of its
// focus distance, pupil magnification 1: N_w = N (1 + m) (W. J. Smith, Modern Optical Engineering,
// 4th ed., "working F-number": the image-side cone's half-angle u' has 1 / (2 sin u') = N b / f
// = N (1 + m) with the sensor at the image distance b = f (1 + m) of the focus). The sensor sits at
// the image distance of the focus distance whatever the point's own distance, so m is the focus
// distance's, f / (d_focus - f) (magnification() above; 0 for a lens focused at infinity). It sets
// the Airy pattern on the sensor (diffraction_sigma_px) and the camera equation's image irradiance
// (sensor.hpp light_budget). Throws std::invalid_argument naming the input for N not a finite
// positive number or m not a finite number >= 0.
double working_f_number(double f_number, double magnification);
// Thin lens: the standoff at which a sensor of size s sees the field cov: cov = s (d - f) / f,
// so d = f (1 + cov / s).
double standoff_for_field_mm(double cov_mm, double sensor_mm, double f_mm);
// Thin lens: a pixel's footprint at the focused standoff, pitch (d - f) / f = pitch / m.
double footprint_mm(double pitch_mm, double f_mm, double d_mm);

// Depth of field of a lens of F-number N focused at d with a circle of confusion c on the sensor:
// near = d f^2 / (f^2 + N c (d - f)); far = d f^2 / (f^2 - N c (d - f)), or +infinity where that
// denominator is <= 0 (beyond the hyperfocal distance).
double dof_near_mm(double d_mm, double f_mm, double f_number, double coc_mm);
double dof_far_mm(double d_mm, double f_mm, double f_number, double coc_mm);
// Diameter on the sensor of the blur circle of an axial point at depth z (along the optical axis)
// through a lens focused at d: the aperture f / N times |b(z) - b(d)| / b(z), which is
// c = f^2 |z - d| / (N z (d - f)). Inverse of the two limits above: blur(near) = blur(far) = c.
double blur_circle_mm(double z_mm, double d_mm, double f_mm, double f_number);

// Scheimpflug: the sensor tilt (from the plane normal to the optical axis) that puts the focus
// plane on a plane making the angle beta with the optical axis: atan(m / tan(beta)). Degrees.
double scheimpflug_tilt_deg(double magnification, double beta_deg);

}  // namespace lts::calc
