// Tests of lts/calc/speckle_2d.hpp: the 2D speckle imager's statistics against closed forms derived
// for it (DESIGN.md "Speckle simulation"): a spot's centroid spread against the linearised result
// and Dorsch, Haeusler and Herrmann (Appl. Opt. 33(7), 1994), size-independent; a line's
// per-column centroid spread and the correlation of neighbouring columns against the linearised
// statistics of the circular pupil's field, computed here by quadrature.
#include <doctest/doctest.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <random>
#include <vector>

#include <Eigen/Dense>

#include "lts/calc/speckle_2d.hpp"
#include "lts/calc/stripe_noise.hpp"

using namespace lts::calc;

namespace {

constexpr double kPi = std::numbers::pi;

// The circular pupil's normalised coherence mu(r) = 2 J1(2 pi f_c r) / (2 pi f_c r) (the Fourier
// transform of the uniform circular pupil over its area; Goodman, Speckle Phenomena in Optics,
// 2007, ch. 5, the speckle size of a circular aperture), the standard library's Bessel function.
double mu_circ(double r, double fc) {
  const double x = 2 * kPi * fc * r;
  return x < 1e-9 ? 1.0 : 2 * std::cyl_bessel_j(1.0, x) / x;
}

// The linearised centroid spread of a speckled Gaussian spot, per axis (derived in DESIGN.md
// "Speckle simulation"): x_c = N / S with N = int x I, S = int I; to first order
// var(x_c) = var(N) / S0^2, and with the circular Gaussian field's moment theorem
// cov(I1, I2) = |J(r1, r2)|^2 (Goodman, Speckle Phenomena, ch. 4, the moment theorem),
// var(N) = integral A(xi) A(eta) |int x h(r - xi) h(r - eta) dr|^2; for a real even h of a binary
// pupil (h * h = h) the inner integral is ((xi + eta) / 2)_x h(xi - eta), so
//   var(x_c) = (1 / (8 pi)) integral |mu(r)|^2 exp(-r^2 / (4 s^2)) d^2r
// for the illumination exp(-r^2 / (2 s^2)): A_c / (8 pi) = 1 / (8 pi^2 f_c^2) for s >> 1 / f_c.
// Radial quadrature, midpoint rule in steps of 1 / (200 f_c) to r = 12 s.
double spot_sd_closed_form(double s, double fc) {
  const double dr = 1 / (200 * fc);
  double sum = 0;
  for (double r = 0.5 * dr; r < 12 * s; r += dr) {
    const double m = mu_circ(r, fc);
    sum += m * m * std::exp(-r * r / (4 * s * s)) * 2 * kPi * r * dr;
  }
  return std::sqrt(sum / (8 * kPi));
}

struct SpotStats {
  double sd = 0;  // per axis, x and y pooled
};

// The spread of a spot's centroid (x and y pooled) over `screens` screens; the phases and the
// Rayleigh amplitudes from the standard library's Mersenne twister (independent of the project's
// generator). The centroid over the whole grid, coordinates from the spot's centre.
SpotStats spot_centroid_sd(double s, double fc, int screens, std::uint64_t seed) {
  const double d = speckle_spacing_2d(s, fc);
  const SpeckleGrid2D g = speckle_grid_2d(-4 * s, 4 * s, -4 * s, 4 * s, d, fc);
  std::vector<double> A(g.size()), u(g.size()), v(g.size()), I(g.size());
  speckle_spot_illumination(g, 0, 0, s, A);
  SpeckleImager2D imager;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  double s2 = 0, s1 = 0;
  for (int k = 0; k < screens; ++k) {
    for (double& x : u) x = U(rng);
    for (double& x : v) x = U(rng);
    imager.image(g, A, fc, u, v, I);
    double S = 0, X = 0, Y = 0;
    for (std::size_t j = 0; j < g.ny; ++j)
      for (std::size_t i = 0; i < g.nx; ++i) {
        const double w = I[j * g.nx + i];
        S += w, X += w * g.x(i), Y += w * g.y(j);
      }
    s1 += X / S + Y / S;
    s2 += (X / S) * (X / S) + (Y / S) * (Y / S);
  }
  const double n = 2.0 * screens, m = s1 / n;
  return {std::sqrt(s2 / n - m * m)};
}

}  // namespace

TEST_CASE("speckle 2D: grid as documented, fully developed, its ensemble mean, the bound on memory") {
  const double fc = 10;  // cycles/mm
  CHECK(speckle_spacing_2d(1.0, fc) == doctest::Approx(1 / (4 * fc)).scale(0));       // 1 / (4 f_c)
  CHECK(speckle_spacing_2d(0.01, fc) == doctest::Approx(0.01).scale(0));              // sigma
  CHECK(speckle_spacing_2d(1e-3, fc) == doctest::Approx(1 / (16 * fc)).scale(0));     // the floor
  CHECK(speckle_spacing_2d(1.0, fc, 0.015) == doctest::Approx(0.015).scale(0));       // the cap
  // A box of 1 x 0.5 mm at d = 0.025: (1 + 0.8) / 0.025 = 72 = 2^3 3^2 and (0.5 + 0.8) / 0.025 = 52
  // -> 54 = 2 3^3, centred on the box.
  const SpeckleGrid2D g = speckle_grid_2d(0, 1, 0, 0.5, 0.025, fc);
  CHECK(g.nx == 72);
  CHECK(g.ny == 54);
  CHECK(0.5 * (g.x(0) + g.x(g.nx - 1)) == doctest::Approx(0.5).scale(0));
  CHECK(0.5 * (g.y(0) + g.y(g.ny - 1)) == doctest::Approx(0.25).scale(0));
  // The bound: a 100 x 100 mm box at 1/40 mm is 4.3e6 x ... samples, over 2^22.
  CHECK_THROWS_WITH_AS(speckle_grid_2d(0, 100, 0, 100, 0.025, fc), doctest::Contains("over the bound of 4194304"),
                       std::invalid_argument);
  CHECK_THROWS_AS(speckle_grid_2d(0, 1, 0, 1, 0.1, fc), std::invalid_argument);  // d > 1 / (2 f_c)
  CHECK_THROWS_AS(speckle_spacing_2d(0, fc), std::invalid_argument);
  CHECK_THROWS_AS(speckle_spacing_2d(1, -1), std::invalid_argument);

  // A wide spot (s = 8 / f_c): within s of its centre the intensity over screens is
  // negative-exponential (Goodman, Speckle Phenomena, eq. 3-44): mean = mean_intensity(), standard
  // deviation = mean (C = 1); pooled over ~600 speckles x 200 screens the errors ~1 %.
  const double s = 8 / fc;
  const SpeckleGrid2D h = speckle_grid_2d(-s, s, -s, s, speckle_spacing_2d(s, fc), fc);
  std::vector<double> A(h.size()), u(h.size()), v(h.size()), I(h.size()), M(h.size());
  speckle_spot_illumination(h, 0, 0, s, A);
  SpeckleImager2D imager;
  imager.mean_intensity(h, A, fc, M);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  double s1 = 0, s2 = 0;
  long count = 0;
  for (int k = 0; k < 200; ++k) {
    for (double& x : u) x = U(rng);
    for (double& x : v) x = U(rng);
    imager.image(h, A, fc, u, v, I);
    for (std::size_t j = 0; j < h.ny; ++j)
      for (std::size_t i = 0; i < h.nx; ++i)
        if (std::hypot(h.x(i), h.y(j)) < s) {
          const double r = I[j * h.nx + i] / M[j * h.nx + i];
          s1 += r, s2 += r * r, ++count;
        }
  }
  const double m = s1 / count, contrast = std::sqrt(s2 / count - m * m) / m;
  CHECK(std::abs(m - 1) < 0.03);
  CHECK(std::abs(contrast - 1) < 0.04);
  // The mean's sum: the illumination's times the share of the DFT's bins the circular pupil passes
  // (the scatterers send light into every direction the grid holds), exact by Parseval.
  double sum_a = 0, sum_m = 0;
  std::size_t passed = 0;
  for (std::size_t k = 0; k < h.size(); ++k) sum_a += A[k], sum_m += M[k];
  for (std::size_t j = 0; j < h.ny; ++j)
    for (std::size_t i = 0; i < h.nx; ++i) {
      auto f = [](std::size_t k, std::size_t n, double dd) {
        return (k <= n / 2 ? double(k) : double(k) - double(n)) / (double(n) * dd);
      };
      const double fx = f(i, h.nx, h.d), fy = f(j, h.ny, h.d);
      passed += fx * fx + fy * fy <= fc * fc;
    }
  CHECK(sum_m == doctest::Approx(sum_a * double(passed) / double(h.size())).epsilon(1e-9).scale(0));
  // About the pupil's area over the band's, pi f_c^2 d^2 = pi / 16.
  CHECK(double(passed) / double(h.size()) == doctest::Approx(kPi / 16).epsilon(0.02).scale(0));
}

TEST_CASE("speckle 2D: a spot's centroid spread is Dorsch's over sqrt 2 per axis, at any spot size") {
  // lambda 660 nm, f 25 mm, d 300 mm: sin u_obs = (f / N) / (2 d), f_c = sin u_obs / lambda, at N
  // 2.8, 5.6 and 11; spots of s = 1 / f_c and 3 / f_c (the illumination's intensity sigma; its image
  // about 1.2 and 3 speckle diameters 1.22 / f_c wide). 1500 screens each, x and y pooled (the
  // spread's standard error 1.3 %).
  //  - the closed form (spot_sd_closed_form) within 6 % (measured 0.957 to 1.003);
  //  - its wide limit sqrt(A_c / (8 pi)) = 1 / (2 sqrt 2 pi f_c) = Dorsch's lateral
  //    lambda / (2 pi sin u_obs) over sqrt 2 (speckle_sigma_lateral_mm): the simulated spread times
  //    sqrt 2 within 20 % of Dorsch at both sizes (size independence; measured 0.91 to 0.95 at
  //    s = 1 / f_c, 0.97 to 0.99 at 3 / f_c);
  //  - the rms of the 2D displacement, sqrt(sd_x^2 + sd_y^2) = sqrt 2 sd, is Dorsch's figure.
  std::uint64_t seed = 21;
  for (double N : {2.8, 5.6, 11.0}) {
    const double sin_u = speckle_sin_u_obs(25, N, 300);
    const double fc = sin_u / 660e-6;
    const double dorsch = speckle_sigma_lateral_mm(660, sin_u);
    CHECK(dorsch == doctest::Approx(1 / (2 * kPi * fc)).epsilon(1e-12).scale(0));
    for (double size : {1.0, 3.0}) {
      const double s = size / fc;
      const double closed = spot_sd_closed_form(s, fc);
      const double sim = spot_centroid_sd(s, fc, 1500, seed++).sd;
      CAPTURE(N);
      CAPTURE(size);
      CAPTURE(sim);
      CAPTURE(closed);
      CAPTURE(dorsch);
      CHECK(std::abs(sim / closed - 1) < 0.06);
      CHECK(std::abs(std::sqrt(2.0) * sim / dorsch - 1) < 0.2);
      // The closed form near its wide limit from one speckle up: 0.954 of it at s = 1 / f_c, 0.985
      // at 3 / f_c.
      // Seen failing (the imager broken, then restored): the pupil's diameter for its radius
      // (2 f_c): sim / closed 0.50 to 0.52; a square pupil |f_x|, |f_y| <= f_c: 0.82 to 0.87.
      CHECK(closed == doctest::Approx(std::sqrt(speckle_coherence_area(fc) / (8 * kPi))).epsilon(0.07).scale(0));
    }
  }
}

namespace {

// The linearised statistics of a line's per-column centroid, by quadrature (DESIGN.md "Speckle
// simulation"). The line A(y) = exp(-y^2 / (2 s^2)), uniform along x; the centroid of column x
// over |y| <= W, y_c = N / S. To first order var(y_c) = var(N) / S0^2 and
// cov(y_c(x), y_c(x + D)) = integral y1 y2 |J(x, y1; x + D, y2)|^2 dy1 dy2 / S0^2, J the image's
// mutual intensity (cov(I1, I2) = |J|^2 for a circular Gaussian field). For the circular pupil the
// integral along x of the scatterers splits the pupil into slits: with f_x = f_c sin t and the
// slit's half width w = f_c cos t,
//   J(y1, y2; D) = integral dt f_c cos t cos(2 pi f_x D) integral dxi A(xi) s_w(y1 - xi) s_w(y2 - xi),
//   s_w(a) = sin(2 pi w a) / (pi a) (the slit |f_y| <= w's impulse response),
// an independent route from the imager's (real-space kernels, no FFT). Midpoint rules: t in 48
// steps, y over [-W, W] and xi over +-6 s in steps of 0.08 / f_c.
struct LineClosedForm {
  double sd = 0;
  std::vector<double> rho;  // per offset D
};
LineClosedForm line_closed_form(double s, double W, double fc, const std::vector<double>& offsets) {
  const double h = 0.08 / fc;
  std::vector<double> ys, xis;
  for (double y = -W + 0.5 * h; y < W; y += h) ys.push_back(y);
  for (double x = -6 * s + 0.5 * h; x < 6 * s; x += h) xis.push_back(x);
  const auto ny = static_cast<Eigen::Index>(ys.size()), nxi = static_cast<Eigen::Index>(xis.size());
  Eigen::VectorXd a(nxi);
  for (Eigen::Index k = 0; k < nxi; ++k) a[k] = std::exp(-xis[k] * xis[k] / (2 * s * s)) * h;
  std::vector<Eigen::MatrixXd> J(offsets.size() + 1, Eigen::MatrixXd::Zero(ny, ny));
  const int nt = 48;
  Eigen::MatrixXd S(ny, nxi);
  for (int it = 0; it < nt; ++it) {
    const double t = -kPi / 2 + (it + 0.5) * kPi / nt, fx = fc * std::sin(t), w = fc * std::cos(t);
    const double weight = fc * std::cos(t) * kPi / nt;
    for (Eigen::Index i = 0; i < ny; ++i)
      for (Eigen::Index k = 0; k < nxi; ++k) {
        const double q = ys[static_cast<std::size_t>(i)] - xis[static_cast<std::size_t>(k)];
        S(i, k) = std::abs(q) < 1e-12 ? 2 * w : std::sin(2 * kPi * w * q) / (kPi * q);
      }
    const Eigen::MatrixXd Jt = S * a.asDiagonal() * S.transpose();
    J[0] += weight * Jt;
    for (std::size_t o = 0; o < offsets.size(); ++o) J[o + 1] += weight * std::cos(2 * kPi * fx * offsets[o]) * Jt;
  }
  Eigen::VectorXd y(ny);
  for (Eigen::Index i = 0; i < ny; ++i) y[i] = ys[static_cast<std::size_t>(i)];
  const double S0 = J[0].diagonal().sum();
  auto cov = [&](const Eigen::MatrixXd& M) { return y.dot(M.cwiseAbs2() * y) / (S0 * S0); };
  LineClosedForm r;
  const double var = cov(J[0]);
  r.sd = std::sqrt(var);
  for (std::size_t o = 0; o < offsets.size(); ++o) r.rho.push_back(cov(J[o + 1]) / var);
  return r;
}

struct LineStats {
  double sd = 0;
  std::vector<double> rho;  // per offset in samples
};
// The simulated line: a period of 32 / f_c along x; per screen the columns every 4 / f_c (8 of
// them, nearly independent: |mu|^2 < 1e-3 at 4 / f_c) and their neighbours at the offsets.
LineStats line_centroid_stats(double s, double W, double fc, const std::vector<int>& offsets, int screens,
                              std::uint64_t seed) {
  const double d = speckle_spacing_2d(s, fc);
  const SpeckleGrid2D g = speckle_grid_2d(0, 24 / fc, -4 * s, 4 * s, d, fc);
  std::vector<double> A(g.size()), u(g.size()), v(g.size()), I(g.size());
  speckle_line_illumination(g, 0, s, A);
  SpeckleImager2D imager;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  auto centroid = [&](std::size_t i) {
    double S = 0, Y = 0;
    for (std::size_t j = 0; j < g.ny; ++j)
      if (std::abs(g.y(j)) <= W) S += I[j * g.nx + i], Y += I[j * g.nx + i] * g.y(j);
    return Y / S;
  };
  const auto step = static_cast<std::size_t>(std::lround(4 / (fc * d)));
  std::vector<double> c0, c1;
  std::vector<std::vector<double>> cd(offsets.size());
  for (int k = 0; k < screens; ++k) {
    for (double& x : u) x = U(rng);
    for (double& x : v) x = U(rng);
    imager.image(g, A, fc, u, v, I);
    for (std::size_t i = 0; i + step <= g.nx; i += step) {
      c0.push_back(centroid(i));
      for (std::size_t o = 0; o < offsets.size(); ++o)
        cd[o].push_back(centroid((i + static_cast<std::size_t>(offsets[o])) % g.nx));
    }
  }
  auto mean = [](const std::vector<double>& x) {
    double m = 0;
    for (double e : x) m += e;
    return m / double(x.size());
  };
  auto covar = [&](const std::vector<double>& x, const std::vector<double>& z) {
    const double mx = mean(x), mz = mean(z);
    double c = 0;
    for (std::size_t i = 0; i < x.size(); ++i) c += (x[i] - mx) * (z[i] - mz);
    return c / double(x.size());
  };
  LineStats r;
  r.sd = std::sqrt(covar(c0, c0));
  for (const auto& z : cd) r.rho.push_back(covar(c0, z) / std::sqrt(covar(c0, c0) * covar(z, z)));
  return r;
}

}  // namespace

TEST_CASE("speckle 2D: a line's column centroid and its correlation along the line, against quadrature") {
  // The N 5.6 case of the spot test (f_c = sin u_obs / lambda). Lines of s = 1 / f_c and 3 / f_c;
  // the centroid over |y| <= W = 3 s + 2 / f_c. 500 screens x 8 columns: the spread's standard
  // error 1.1 %, a correlation's about 0.015.
  //  - the column's spread within 6 % of the quadrature (measured 0.987 and 1.015);
  //  - the correlation of columns D = 1/4, 1/2 and 3/4 of 1 / f_c apart within 0.05 of the
  //    quadrature's; in the wide-line limit the quadrature's rho(D) is
  //    integral |mu(D, y)|^2 dy / integral |mu(0, y)|^2 dy (the pupil's |mu|^2 cut along y), which
  //    is checked against the wide line to 0.05 (the speckle's length along the line). Measured:
  //    rho(1/4) 0.483 and 0.491 against 0.498 and 0.501, rho(1/2) 0.071 and 0.031 against 0.043 and
  //    0.048, rho(3/4) 0.042 and 0.039 against 0.039 and 0.043; the cut 0.501, 0.049, 0.044 (the
  //    pupil's |mu|^2 on the line itself: 0.521, 0.033, 0.014);
  //  - a wide line's spread: the 1D form sigma^2 = L_y s_img / (4 sqrt pi) with the circular
  //    pupil's L_y = integral |mu(0, y)|^2 dy = 16 / (3 pi^2 f_c) (integral J1(x)^2 / x^2 dx =
  //    4 / (3 pi)) and s_img ~ s: within 15 % at s = 3 / f_c (measured 1.02).
  // Seen failing (the imager broken, then restored): a square pupil, rho(1/4) 0.36 and 0.40 (its
  // separable sinc^2(2 f_c D) = 0.405) and the narrow line's spread 0.91 of the quadrature; the
  // pupil's diameter for its radius: spreads 0.70 and 0.71, rho(1/4) 0.06 and 0.04.
  const double sin_u = speckle_sin_u_obs(25, 5.6, 300), fc = sin_u / 660e-6;
  const std::vector<int> off_samples = {1, 2, 3};
  std::uint64_t seed = 41;
  for (double size : {1.0, 3.0}) {
    const double s = size / fc, W = 3 * s + 2 / fc;
    const double d = speckle_spacing_2d(s, fc);
    std::vector<double> off;
    for (int k : off_samples) off.push_back(k * d);
    CHECK(d == doctest::Approx(0.25 / fc).scale(0));
    const LineClosedForm q = line_closed_form(s, W, fc, off);
    const LineStats sim = line_centroid_stats(s, W, fc, off_samples, 500, seed++);
    CAPTURE(size);
    CAPTURE(sim.sd);
    CAPTURE(q.sd);
    CHECK(std::abs(sim.sd / q.sd - 1) < 0.06);
    for (std::size_t o = 0; o < off.size(); ++o) {
      CAPTURE(off[o] * fc);
      CAPTURE(sim.rho[o]);
      CAPTURE(q.rho[o]);
      CHECK(std::abs(sim.rho[o] - q.rho[o]) < 0.05);
      if (size == 3.0) {
        // The pupil's |mu|^2 cut along y, by quadrature to 40 / f_c.
        double num = 0, den = 0;
        for (double y = 0.5e-3 / fc; y < 40 / fc; y += 1e-3 / fc) {
          num += std::pow(mu_circ(std::hypot(off[o], y), fc), 2);
          den += std::pow(mu_circ(y, fc), 2);
        }
        CAPTURE(num / den);
        CHECK(std::abs(q.rho[o] - num / den) < 0.05);
      }
    }
    if (size == 3.0) {
      const double Ly = 16 / (3 * kPi * kPi * fc);
      CHECK(sim.sd == doctest::Approx(std::sqrt(Ly * s / (4 * std::sqrt(kPi)))).epsilon(0.15).scale(0));
    }
  }
}
