#pragma once
// Speckle of a laser line or spot on an optically rough surface, simulated in two dimensions
// (DESIGN.md "Speckle simulation"): the object field sqrt(A(x, y)) r_ij exp(i phi_ij) on a square
// grid of spacing d (A the illumination's intensity, r_ij Rayleigh with E r^2 = 1 and phi_ij
// uniform on [0, 2 pi), independent per sample: a circular complex Gaussian field, fully developed
// speckle of contrast 1; Goodman, "Speckle Phenomena in Optics", 2007, sec. 2.3), imaged through a
// circular pupil at the coherent cut-off f_c = sin u / lambda (cycles per unit length, the pupil's
// RADIUS seen from the point; Goodman, "Introduction to Fourier Optics", 3rd ed., 2005, sec. 6.2):
// the 2D DFT of the field, zero outside f_x^2 + f_y^2 <= f_c^2, transformed back; the intensity is
// |U|^2. Unit magnification: x, y in the caller's unit (object mm, or sensor pixels with the
// image-side sin u'). The 2D DFT is Eigen's unsupported/Eigen/FFT (kissfft) over the rows, then
// over the columns. Pure math, no I/O, no generator: the phases and amplitudes come in as uniforms
// in [0, 1) drawn by the caller. Index of sample (i, j) (x_i, y_j): j * nx + i (x fastest).
#include <cstddef>
#include <memory>
#include <span>

namespace lts::calc {

struct SpeckleGrid2D {
  double x0 = 0, y0 = 0;  // the first sample's coordinates
  double d = 0;           // the spacing, both axes
  std::size_t nx = 0, ny = 0;
  double x(std::size_t i) const { return x0 + static_cast<double>(i) * d; }
  double y(std::size_t j) const { return y0 + static_cast<double>(j) * d; }
  std::size_t size() const { return nx * ny; }
};

// The default bound on a grid's samples, 2^22: the imager holds about 64 bytes per sample (the
// complex field and its transform, the cached transfer function, the caller's illumination,
// uniforms and intensity), 270 MB at the bound.
inline constexpr std::size_t kSpeckleMaxSamples2D = std::size_t{1} << 22;

// The grid's spacing for a feature of intensity standard deviation sigma (the line's width or
// the spot's) under the cut-off f_c: d = min(1 / (4 f_c), max(sigma, 1 / (16 f_c))), capped at
// max_d when max_d > 0. 1 / (4 f_c) samples the image intensity (band 2 f_c) at its Nyquist rate
// and keeps the pupil (radius f_c) inside the DFT's band 1 / (2 d) with a factor two to spare;
// d <= sigma samples the illumination well enough: a sampled Gaussian's sum, centre and second
// moment are those of the continuous one to 2 exp(-2 pi^2 (sigma / d)^2) by Poisson summation,
// 5e-9 at d = sigma (each sample is a circular complex Gaussian scatterer, so the density of
// scatterers does not matter); no finer than 1 / (16 f_c): a feature narrower than that is lit by
// one scatterer per speckle, where the speckle cannot move it. Throws std::invalid_argument naming sigma or f_c
// when not finite and positive.
double speckle_spacing_2d(double sigma, double cutoff, double max_d = 0);

// The grid of spacing d over [x_lo, x_hi] x [y_lo, y_hi] widened by 4 / f_c on every side (the
// circular pupil's Airy ringing to four speckle diameters: the DFT is circular and what leaks
// beyond wraps round), each side's count the next 2^a 3^b 5^c >= 16 (sizes kissfft factors
// fast), centred on the box. Throws std::invalid_argument naming the input when the box is not
// finite and ordered, d or f_c not positive, or when nx * ny would exceed max_samples (the
// message gives both counts).
SpeckleGrid2D speckle_grid_2d(double x_lo, double x_hi, double y_lo, double y_hi, double d, double cutoff,
                              std::size_t max_samples = kSpeckleMaxSamples2D);

// Illuminations (intensities) on a grid, peak 1: a Gaussian spot of intensity standard deviation
// sigma at (xc, yc), exp(-((x - xc)^2 + (y - yc)^2) / (2 sigma^2)); a Gaussian line along x
// centred at y = yc, exp(-(y - yc)^2 / (2 sigma^2)), uniform in x (the grid is periodic, so the
// line has no ends). out: g.size().
void speckle_spot_illumination(const SpeckleGrid2D& g, double xc, double yc, double sigma, std::span<double> out);
void speckle_line_illumination(const SpeckleGrid2D& g, double yc, double sigma, std::span<double> out);

// The coherence area of the circular pupil's speckle, A_c = integral |mu|^2 d^2r = 1 / (pi f_c^2)
// (mu = 2 J1(2 pi f_c r) / (2 pi f_c r), the pupil's normalised impulse response; by Parseval the
// inverse of the pupil's area in frequency; Goodman, Speckle Phenomena in Optics, 2007, ch. 5).
double speckle_coherence_area(double cutoff);

// One imager holds the FFT's plans, buffers and the last grid's transfer function: reuse it (one
// per thread).
class SpeckleImager2D {
 public:
  SpeckleImager2D();
  ~SpeckleImager2D();
  SpeckleImager2D(const SpeckleImager2D&) = delete;
  SpeckleImager2D& operator=(const SpeckleImager2D&) = delete;

  // The speckled image intensity |U|^2 on g of the illumination (intensities, g.size()) with the
  // cut-off f_c, from the phases 2 pi phase_uniforms (g.size()) and, when amplitude_uniforms is not
  // empty (g.size()), the Rayleigh amplitudes sqrt(-ln(1 - v)) (without them each sample is a
  // unit phasor and the contrast is below 1). Scale: a flat field of amplitude 1 images to 1 when
  // the pupil passes everything; the ensemble mean is mean_intensity's. intensity: g.size().
  void image(const SpeckleGrid2D& g, std::span<const double> illumination, double cutoff,
             std::span<const double> phase_uniforms, std::span<const double> amplitude_uniforms,
             std::span<double> intensity);
  // The ensemble mean of image()'s intensity (exact for independent uniform phases and E r^2 = 1):
  // the illumination convolved (circularly) with |h|^2, h the pupil's discrete impulse response,
  // through the DFT of |h|^2 (cached for the last grid shape and cut-off).
  void mean_intensity(const SpeckleGrid2D& g, std::span<const double> illumination, double cutoff,
                      std::span<double> intensity);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace lts::calc
