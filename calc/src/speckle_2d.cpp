// The simulated 2D speckle of a laser line or spot (speckle_2d.hpp; DESIGN.md "Speckle simulation").
#include "lts/calc/speckle_2d.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include <unsupported/Eigen/FFT>

namespace lts::calc {
namespace {

using Complex = std::complex<double>;

void check_positive(double v, const char* name) {
  if (!std::isfinite(v) || v <= 0) throw std::invalid_argument(std::string(name) + " must be a finite positive number");
}

// The smallest 2^a 3^b 5^c >= n.
std::size_t good_fft_size(std::size_t n) {
  for (std::size_t m = std::max<std::size_t>(n, 1);; ++m) {
    std::size_t r = m;
    for (std::size_t p : {2, 3, 5})
      while (r % p == 0) r /= p;
    if (r == 1) return m;
  }
}

// The signed frequency of DFT bin k of n samples of spacing d (cycles per unit).
double bin_frequency(std::size_t k, std::size_t n, double d) {
  const double ks = k <= n / 2 ? static_cast<double>(k) : static_cast<double>(k) - static_cast<double>(n);
  return ks / (static_cast<double>(n) * d);
}

}  // namespace

struct SpeckleImager2D::Impl {
  Eigen::FFT<double> fft;
  std::vector<Complex> field, line_in, line_out;
  // The DFT of |h|^2 for the grid shape (nx, ny) and f_c d (the pupil in bins), real.
  std::vector<double> otf;
  std::size_t otf_nx = 0, otf_ny = 0;
  double otf_fcd = -1;

  // In place over field (ny rows of nx, spacing d): the 1D transforms of the rows, then of the
  // columns (forward; the reverse order inverse). Pruned: only the columns of |f_x| <= fx_max take
  // their column transform; forward, the others are zeroed (the caller's filter zeroes them
  // anyway), inverse they must be zero already. A 2D DFT whose spectrum is zero outside a band of
  // columns, so it saves that share of the column pass and nothing is approximated.
  void transform(bool forward, const SpeckleGrid2D& g, double fx_max) {
    const std::size_t nx = g.nx, ny = g.ny;
    line_in.resize(std::max(nx, ny));
    line_out.resize(std::max(nx, ny));
    auto rows = [&] {
      for (std::size_t j = 0; j < ny; ++j) {
        Complex* row = field.data() + j * nx;
        std::copy(row, row + nx, line_in.begin());
        if (forward)
          fft.fwd(line_out.data(), line_in.data(), static_cast<Eigen::Index>(nx));
        else
          fft.inv(line_out.data(), line_in.data(), static_cast<Eigen::Index>(nx));  // carries 1 / nx
        std::copy(line_out.begin(), line_out.begin() + static_cast<std::ptrdiff_t>(nx), row);
      }
    };
    auto columns = [&] {
      for (std::size_t i = 0; i < nx; ++i) {
        if (std::abs(bin_frequency(i, nx, g.d)) > fx_max) {
          if (forward)
            for (std::size_t j = 0; j < ny; ++j) field[j * nx + i] = 0;
          continue;
        }
        for (std::size_t j = 0; j < ny; ++j) line_in[j] = field[j * nx + i];
        if (forward)
          fft.fwd(line_out.data(), line_in.data(), static_cast<Eigen::Index>(ny));
        else
          fft.inv(line_out.data(), line_in.data(), static_cast<Eigen::Index>(ny));
        for (std::size_t j = 0; j < ny; ++j) field[j * nx + i] = line_out[j];
      }
    };
    if (forward)
      rows(), columns();
    else
      columns(), rows();
  }

  // Zero the spectrum in field outside the circular pupil f_x^2 + f_y^2 <= f_c^2.
  void apply_pupil(const SpeckleGrid2D& g, double cutoff) {
    const double fc2 = cutoff * cutoff;
    for (std::size_t j = 0; j < g.ny; ++j) {
      const double fy = bin_frequency(j, g.ny, g.d);
      for (std::size_t i = 0; i < g.nx; ++i) {
        const double fx = bin_frequency(i, g.nx, g.d);
        if (fx * fx + fy * fy > fc2) field[j * g.nx + i] = 0;
      }
    }
  }

  const std::vector<double>& transfer(const SpeckleGrid2D& g, double cutoff) {
    if (otf_nx == g.nx && otf_ny == g.ny && otf_fcd == cutoff * g.d) return otf;
    // h = IDFT(pupil mask); the DFT of |h|^2.
    // (The autocorrelation of the pupil is zero beyond 2 f_c; on the circular grid what wraps lands
    // within the band, which the pruning at 2 f_c keeps whole when 2 f_c >= 1 / (2 d).)
    field.assign(g.size(), Complex(1, 0));
    apply_pupil(g, cutoff);
    transform(false, g, cutoff);
    for (Complex& c : field) c = std::norm(c);
    transform(true, g, 2 * cutoff);
    otf.resize(g.size());
    for (std::size_t k = 0; k < g.size(); ++k) otf[k] = field[k].real();
    otf_nx = g.nx, otf_ny = g.ny, otf_fcd = cutoff * g.d;
    return otf;
  }
};

SpeckleImager2D::SpeckleImager2D() : impl_(std::make_unique<Impl>()) {}
SpeckleImager2D::~SpeckleImager2D() = default;

double speckle_spacing_2d(double sigma, double cutoff, double max_d) {
  check_positive(sigma, "speckle 2D: the feature's sigma");
  check_positive(cutoff, "speckle 2D: the pupil's cut-off f_c");
  double d = std::min(1.0 / (4 * cutoff), std::max(sigma, 1.0 / (16 * cutoff)));
  if (max_d > 0) d = std::min(d, max_d);
  return d;
}

SpeckleGrid2D speckle_grid_2d(double x_lo, double x_hi, double y_lo, double y_hi, double d, double cutoff,
                              std::size_t max_samples) {
  if (!std::isfinite(x_lo) || !std::isfinite(x_hi) || x_hi < x_lo)
    throw std::invalid_argument("speckle 2D: the box's x range must be finite and ordered");
  if (!std::isfinite(y_lo) || !std::isfinite(y_hi) || y_hi < y_lo)
    throw std::invalid_argument("speckle 2D: the box's y range must be finite and ordered");
  check_positive(d, "speckle 2D: the grid's spacing d");
  check_positive(cutoff, "speckle 2D: the pupil's cut-off f_c");
  if (cutoff * d > 0.5) throw std::invalid_argument("speckle 2D: the grid's spacing d must be at most 1 / (2 f_c)");
  const double margin = 4 / cutoff;
  const double sx = (x_hi - x_lo + 2 * margin) / d, sy = (y_hi - y_lo + 2 * margin) / d;
  const double limit = static_cast<double>(max_samples);
  if (!(sx * sy <= limit))
    throw std::invalid_argument("speckle 2D: the grid would hold " + std::to_string(static_cast<long long>(sx * sy)) +
                                " samples, over the bound of " + std::to_string(max_samples) +
                                " (a coarser spacing or a smaller box)");
  SpeckleGrid2D g;
  g.d = d;
  g.nx = good_fft_size(std::max<std::size_t>(16, static_cast<std::size_t>(std::ceil(sx))));
  g.ny = good_fft_size(std::max<std::size_t>(16, static_cast<std::size_t>(std::ceil(sy))));
  if (g.nx * g.ny > max_samples)
    throw std::invalid_argument("speckle 2D: the grid would hold " + std::to_string(g.nx * g.ny) +
                                " samples, over the bound of " + std::to_string(max_samples) +
                                " (a coarser spacing or a smaller box)");
  g.x0 = 0.5 * (x_lo + x_hi) - 0.5 * static_cast<double>(g.nx - 1) * d;
  g.y0 = 0.5 * (y_lo + y_hi) - 0.5 * static_cast<double>(g.ny - 1) * d;
  return g;
}

void speckle_spot_illumination(const SpeckleGrid2D& g, double xc, double yc, double sigma, std::span<double> out) {
  check_positive(sigma, "speckle 2D: the spot's sigma");
  if (out.size() != g.size()) throw std::invalid_argument("speckle 2D: the illumination must hold one value per sample");
  const double k = 1 / (2 * sigma * sigma);
  for (std::size_t j = 0; j < g.ny; ++j) {
    const double dy = g.y(j) - yc;
    for (std::size_t i = 0; i < g.nx; ++i) {
      const double dx = g.x(i) - xc;
      out[j * g.nx + i] = std::exp(-(dx * dx + dy * dy) * k);
    }
  }
}

void speckle_line_illumination(const SpeckleGrid2D& g, double yc, double sigma, std::span<double> out) {
  check_positive(sigma, "speckle 2D: the line's sigma");
  if (out.size() != g.size()) throw std::invalid_argument("speckle 2D: the illumination must hold one value per sample");
  for (std::size_t j = 0; j < g.ny; ++j) {
    const double dy = g.y(j) - yc, a = std::exp(-dy * dy / (2 * sigma * sigma));
    std::fill_n(out.begin() + static_cast<std::ptrdiff_t>(j * g.nx), g.nx, a);
  }
}

double speckle_coherence_area(double cutoff) {
  check_positive(cutoff, "speckle 2D: the pupil's cut-off f_c");
  return 1 / (std::numbers::pi * cutoff * cutoff);
}

void SpeckleImager2D::image(const SpeckleGrid2D& g, std::span<const double> illumination, double cutoff,
                            std::span<const double> phase_uniforms, std::span<const double> amplitude_uniforms,
                            std::span<double> intensity) {
  const std::size_t n = g.size();
  if (illumination.size() != n || phase_uniforms.size() != n || intensity.size() != n ||
      (!amplitude_uniforms.empty() && amplitude_uniforms.size() != n))
    throw std::invalid_argument(
        "speckle 2D: illumination, uniforms and intensity must hold one value per grid sample");
  check_positive(cutoff, "speckle 2D: the pupil's cut-off f_c");
  Impl& m = *impl_;
  m.field.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    double amp = std::sqrt(std::max(0.0, illumination[k]));
    if (!amplitude_uniforms.empty()) amp *= std::sqrt(-std::log1p(-amplitude_uniforms[k]));
    m.field[k] = std::polar(amp, 2 * std::numbers::pi * phase_uniforms[k]);
  }
  m.transform(true, g, cutoff);
  m.apply_pupil(g, cutoff);
  m.transform(false, g, cutoff);
  for (std::size_t k = 0; k < n; ++k) intensity[k] = std::norm(m.field[k]);
}

void SpeckleImager2D::mean_intensity(const SpeckleGrid2D& g, std::span<const double> illumination, double cutoff,
                                     std::span<double> intensity) {
  const std::size_t n = g.size();
  if (illumination.size() != n || intensity.size() != n)
    throw std::invalid_argument("speckle 2D: illumination and intensity must hold one value per grid sample");
  check_positive(cutoff, "speckle 2D: the pupil's cut-off f_c");
  Impl& m = *impl_;
  const std::vector<double>& otf = m.transfer(g, cutoff);
  m.field.resize(n);
  for (std::size_t k = 0; k < n; ++k) m.field[k] = illumination[k];
  m.transform(true, g, 2 * cutoff);
  for (std::size_t k = 0; k < n; ++k) m.field[k] *= otf[k];
  m.transform(false, g, 2 * cutoff);
  for (std::size_t k = 0; k < n; ++k) intensity[k] = std::max(0.0, m.field[k].real());
}

}  // namespace lts::calc
