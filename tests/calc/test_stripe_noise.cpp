// Tests of lts/calc/stripe_noise.hpp: speckle (Dorsch et al. 1994) by hand, the peak detectors'
// closed forms against an independent Monte Carlo of each detector on a sampled Gaussian line,
// the line's width seen, the light budget and the binding limit.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>
#include <vector>

#include "lts/calc/stripe_noise.hpp"

using namespace lts::calc;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;


// The model of stripe_noise.hpp written here independently: the pixel integrals of a Gaussian
// line by std::erf (not the library's tail-wise form), and the three detectors from their textbook
// definitions (Fisher & Naidu 1996; Blais & Rioux 1986) with lts-sim's options, on the pixels
// k = -R..R (index k + R).
std::vector<double> pixels(double s, double phase, int R) {
  std::vector<double> I(2 * R + 1);
  const double A = std::erf(0.5 / (std::numbers::sqrt2 * s));  // the centred line's brightest pixel
  for (int k = -R; k <= R; ++k)
    I[k + R] = 0.5 * (std::erf((k + 0.5 - phase) / (std::numbers::sqrt2 * s)) -
                      std::erf((k - 0.5 - phase) / (std::numbers::sqrt2 * s))) / A;
  return I;
}
int arg_max(const std::vector<double>& I) {
  int m = 0;
  for (int i = 1; i < static_cast<int>(I.size()); ++i)
    if (I[i] > I[m]) m = i;
  return m;
}
// threshold T = max / 2; the run above T around the maximum, weights I - T
double cog_t(const std::vector<double>& I) {
  const int m = arg_max(I);
  const double T = 0.5 * I[m];
  double sw = 0, swi = 0;
  for (int i = m; i >= 0 && I[i] > T; --i) sw += I[i] - T, swi += (I[i] - T) * i;
  for (int i = m + 1; i < static_cast<int>(I.size()) && I[i] > T; ++i) sw += I[i] - T, swi += (I[i] - T) * i;
  return swi / sw;
}
double gauss3_t(const std::vector<double>& I) {
  const int m = arg_max(I);
  if (!(I[m - 1] > 0 && I[m + 1] > 0)) return std::nan("");
  const double a = std::log(I[m - 1]), b = std::log(I[m]), c = std::log(I[m + 1]);
  return m + 0.5 * (a - c) / (a - 2 * b + c);
}
// box filter of 2 h + 1, differences d_i = S_(i+1) - S_i at i + 1/2; the + to - change next to the
// maximum of S, linear between the two differences
double zero_t(const std::vector<double>& I, int h) {
  const int n = static_cast<int>(I.size());
  std::vector<double> S(n, 0.0);
  for (int i = h; i < n - h; ++i)
    for (int j = -h; j <= h; ++j) S[i] += I[i + j] / (2 * h + 1);
  const int m = arg_max(S);
  const double dl = S[m] - S[m - 1], dr = S[m + 1] - S[m];  // at m - 1/2 and m + 1/2
  if (dr > 0) return m + 0.5 + dr / (dr - (S[m + 2] - S[m + 1]));  // (a tie: not met here)
  return m - 0.5 + dl / (dl - dr);
}
double detect_t(PeakDetector d, const std::vector<double>& I, int h) {
  return d == PeakDetector::centre_of_gravity ? cog_t(I) : d == PeakDetector::gaussian_fit ? gauss3_t(I) : zero_t(I, h);
}
int half_width_of(double w) { return static_cast<int>(std::lround(w / 8)); }  // round(sigma / 2)

// The detector's RMS error over 6000 columns of a line of width w at uniform random phases, each
// column's pixels given their noise by add_noise(I); n_out the columns with a peak.
template <class AddNoise>
double monte_carlo_rms_px(PeakDetector d, double w, std::mt19937_64& rng, AddNoise add_noise, int& n_out) {
  std::uniform_real_distribution<double> U(-0.5, 0.5);
  const int R = static_cast<int>(std::ceil(w)) + 6;
  double se = 0;
  int n = 0;
  for (int t = 0; t < 6000; ++t) {
    const double phase = U(rng);
    std::vector<double> I = pixels(w / 4, phase, R);
    add_noise(I);
    const double x = detect_t(d, I, half_width_of(w));
    if (std::isnan(x)) continue;
    se += (x - R - phase) * (x - R - phase);
    ++n;
  }
  n_out = n;
  return std::sqrt(se / n);
}


// One cell of the Monte Carlo comparisons below: the model within 20 % of the Monte Carlo's RMS
// over more than 1000 columns with a peak; worst the largest |model / mc - 1| so far.
void check_cell(PeakDetector d, double w, double snr, double mc, double model, int n, double& worst) {
  CAPTURE(to_string(d));
  CAPTURE(w);
  CAPTURE(snr);
  CAPTURE(mc);
  CAPTURE(model);
  REQUIRE(n > 1000);
  CHECK(std::abs(model / mc - 1) < 0.20);
  worst = std::max(worst, std::abs(model / mc - 1));
}

}  // namespace

TEST_CASE("speckle sigma_z: Dorsch et al. 1994 on the paper's example and the issue's figure") {
  // Paper example: f 50 mm, N 8, d 150 mm: sin u = 6.25 / 300; 660 nm; theta = beta = 30 deg.
  const double su = speckle_sin_u_obs(50, 8, 150);
  CHECK(su == doctest::Approx(6.25 / 300).epsilon(1e-15).scale(0));
  // by hand: 660e-6 / (2 pi 0.0208333 0.5) = 0.0100841 mm (DESIGN.md: 10.1 um)
  CHECK(speckle_sigma_z_mm(660, su, 30 * kDeg) == doctest::Approx(0.0100841).epsilon(1e-5).scale(0));
  // the figure: sin u = 0.01, theta 30 deg: 21.0 um
  CHECK(speckle_sigma_z_mm(660, 0.01, 30 * kDeg) == doctest::Approx(0.0210085).epsilon(1e-5).scale(0));
  // contrast scales it; the lateral part is the sin theta = 1 case
  CHECK(speckle_sigma_z_mm(660, 0.01, 30 * kDeg, 0.5) == doctest::Approx(0.0105042).epsilon(1e-5).scale(0));
  CHECK(speckle_sigma_lateral_mm(660, 0.01) == doctest::Approx(0.0105042).epsilon(1e-5).scale(0));
  CHECK_THROWS_AS(speckle_sin_u_obs(50, 0, 150), std::invalid_argument);
  CHECK_THROWS_AS(speckle_sigma_z_mm(660, 0.01, 0.0), std::invalid_argument);
  CHECK_THROWS_AS(speckle_sigma_z_mm(-1, 0.01, 0.5), std::invalid_argument);
}

TEST_CASE("peak detectors: the bias over the phase against an independent implementation") {
  // The RMS over 1000 phases (midpoints) of the test's own detectors on its own pixel integrals,
  // against the library's table (64 phases, interpolated in the width): within 3 % or 5e-4 px (the
  // centre of gravity's bias jumps where a pixel crosses its threshold, so the quadratures differ
  // a little). Widths off the table's nodes.
  for (PeakDetector d : {PeakDetector::centre_of_gravity, PeakDetector::gaussian_fit, PeakDetector::zero_crossing})
    for (double w : {0.31, 0.5, 0.77, 1.0, 1.3, 2.0, 2.5, 3.3, 4.6, 7.0, 10.0}) {
      if (d == PeakDetector::gaussian_fit && w < 0.5) continue;  // its neighbours underflow
      const int R = static_cast<int>(std::ceil(w)) + 6;
      double b2 = 0;
      constexpr int kN = 1000;
      for (int p = 0; p < kN; ++p) {
        const double phase = (p + 0.5) / kN - 0.5;
        const double e = detect_t(d, pixels(w / 4, phase, R), half_width_of(w)) - R - phase;
        b2 += e * e / kN;
      }
      CAPTURE(to_string(d));
      CAPTURE(w);
      const double lib = peak_bias_rms_px(d, w), mine = std::sqrt(b2);
      CAPTURE(lib);
      CAPTURE(mine);
      CHECK(std::abs(lib - mine) <= std::max(0.03 * mine, 5e-4));
      // the bias at one phase, the library's direct evaluation against the test's (1e-9 px)
      const double phase = 0.3;
      CHECK(std::abs(peak_bias_px(d, w, phase) - (detect_t(d, pixels(w / 4, phase, R), half_width_of(w)) - R - phase)) < 1e-9);
    }
  // By hand: a line far narrower than a pixel falls in one pixel (its neighbours 0 to a double), so
  // the centre of gravity and the zero crossing return that pixel's centre, the error -phase, and
  // the RMS over the phase tends to 1 / sqrt(12) = 0.2887 px (the quantiser's); the fit finds no
  // peak. A centred line has no bias (symmetry).
  CHECK(peak_bias_px(PeakDetector::centre_of_gravity, 0.01, 0.3) == doctest::Approx(-0.3).epsilon(1e-12).scale(0));
  CHECK(peak_bias_px(PeakDetector::zero_crossing, 0.01, 0.3) == doctest::Approx(-0.3).epsilon(1e-12).scale(0));
  CHECK(std::isnan(peak_bias_px(PeakDetector::gaussian_fit, 0.01, 0.3)));
  for (PeakDetector d : {PeakDetector::centre_of_gravity, PeakDetector::gaussian_fit, PeakDetector::zero_crossing})
    CHECK(std::abs(peak_bias_px(d, 2.0, 0.0)) < 1e-12);
  CHECK(peak_bias_rms_px(PeakDetector::centre_of_gravity, kMinLineWidthPx) > 0.26);
  CHECK(peak_bias_rms_px(PeakDetector::centre_of_gravity, kMinLineWidthPx) < 1 / std::sqrt(12.0));
  CHECK_THROWS_AS(peak_bias_px(PeakDetector::zero_crossing, 2.0, 0.6), std::invalid_argument);
}

TEST_CASE("peak detectors: sigma_v against a Monte Carlo of the model over phase and noise") {
  // The model itself (white noise A / snr at every pixel, the column clipped at 0, a uniform
  // phase), drawn here with the standard library's generator on the test's own pixel integrals
  // and detectors: the RMS of (detected - true) over the columns with a peak against
  // peak_sigma_v_px, within 20 % over w 0.5-10 px and snr 10-1000. 6000 columns per cell: the
  // RMS to about 1-2 %.
  std::mt19937_64 rng(2026);
  std::normal_distribution<double> N(0.0, 1.0);
  double worst = 0;
  for (PeakDetector d : {PeakDetector::centre_of_gravity, PeakDetector::gaussian_fit, PeakDetector::zero_crossing})
    for (double w : {0.5, 0.7, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 10.0})
      for (double snr : {10.0, 30.0, 100.0, 1000.0}) {
        int n = 0;
        const double mc = monte_carlo_rms_px(d, w, rng, [&](std::vector<double>& I) {
          for (double& x : I) x = std::max(0.0, x + N(rng) / snr);
        }, n);
        const double model = peak_sigma_v_px(d, w, snr);
        check_cell(d, w, snr, mc, model, n, worst);
      }
  MESSAGE("worst |model / Monte Carlo - 1| = " << worst);
}

TEST_CASE("peak detectors: sigma_v under shot and read noise against a Monte Carlo of the model") {
  // The model under signal-dependent noise (PeakNoise: pixel variance S_i + r^2 electrons) drawn
  // here with the standard library's Poisson and normal generators on the test's own pixel
  // integrals and detectors: A_e electrons in the centred line's brightest pixel, read noise 3 e
  // (shot fraction 0.92 at snr 10, 0.9999 at 1000), the column clipped at 0; the RMS of
  // (detected - true) over the columns with a peak against peak_sigma_v_px, within 20 % over
  // w 0.5-10 px and snr 10-1000 (measured: within 6.3 %). The white model at the same snr (the
  // shot fraction ignored) fails 26 of these 108 cells, by up to 1.8 times (the 3-point fit on
  // lines of 0.5-3 px; the others' noise at snr 10-30 on wider lines).
  std::mt19937_64 rng(2027);
  std::normal_distribution<double> N(0.0, 1.0);
  const double read_e = 3;
  double worst = 0;
  for (PeakDetector d : {PeakDetector::centre_of_gravity, PeakDetector::gaussian_fit, PeakDetector::zero_crossing})
    for (double snr : {10.0, 30.0, 100.0, 1000.0}) {
      const double a_e = 0.5 * (snr * snr + std::sqrt(snr * snr * snr * snr + 4 * snr * snr * read_e * read_e));
      const PeakNoise noise = peak_noise_from_electrons(a_e, read_e);
      // by hand: snr = A / sqrt(A + r^2), f = A / (A + r^2)
      CHECK(noise.snr == doctest::Approx(snr).epsilon(1e-12).scale(0));
      CHECK(noise.shot_fraction == doctest::Approx(a_e / (a_e + 9)).epsilon(1e-12).scale(0));
      for (double w : {0.5, 0.7, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 10.0}) {
        int n = 0;
        const double mc = monte_carlo_rms_px(d, w, rng, [&](std::vector<double>& I) {
          for (double& x : I) {
            const double shot = static_cast<double>(std::poisson_distribution<long long>(a_e * x)(rng));
            x = std::max(0.0, (shot + read_e * N(rng)) / a_e);
          }
        }, n);
        const double model = peak_sigma_v_px(d, w, noise);
        check_cell(d, w, snr, mc, model, n, worst);
      }
    }
  MESSAGE("worst |model / Monte Carlo - 1| = " << worst);
  // White noise is the shot fraction 0: the snr-only function, bit for bit
  for (PeakDetector d : {PeakDetector::centre_of_gravity, PeakDetector::gaussian_fit, PeakDetector::zero_crossing})
    for (double w : {0.4, 1.3, 5.0})
      for (double snr : {15.0, 300.0}) {
        CHECK(peak_sigma_v_px(d, w, PeakNoise{snr, 0.0}) == peak_sigma_v_px(d, w, snr));
        CHECK(peak_noise_sigma_px(d, w, PeakNoise{snr, 0.0}) == peak_noise_sigma_px(d, w, snr));
      }
  CHECK_THROWS_AS(peak_sigma_v_px(PeakDetector::gaussian_fit, 4, PeakNoise{50, 1.5}), std::invalid_argument);
  CHECK_THROWS_AS(peak_sigma_v_px(PeakDetector::gaussian_fit, 4, PeakNoise{0, 0.5}), std::invalid_argument);
  CHECK_THROWS_AS(peak_noise_from_electrons(0, 3), std::invalid_argument);
  CHECK_THROWS_AS(peak_noise_from_electrons(100, -1), std::invalid_argument);
}

TEST_CASE("peak detectors: the first-order noise under shot noise against the test's own derivatives") {
  // sigma_noise^2 = phase mean of sum_i (dx/dI_i)^2 (f I_i + 1 - f) / snr^2 with the derivatives by
  // central differences of the test's detectors on its own pixel integrals (1000 phases): at f = 1
  // (pure shot noise) within 3 %, and linear in f between the white and the shot figure; below
  // the white figure (the flanks carry less noise than the peak). With the shot table replaced by
  // the white one, 24 of these 36 checks fail.
  for (PeakDetector d : {PeakDetector::centre_of_gravity, PeakDetector::zero_crossing, PeakDetector::gaussian_fit})
    for (double w : {2.0, 3.0, 5.0, 8.0}) {
      const int R = static_cast<int>(std::ceil(w)) + 6, h = half_width_of(w);
      double shot = 0;
      constexpr int kN = 1000;
      for (int p = 0; p < kN; ++p) {
        const double phase = (p + 0.5) / kN - 0.5;
        std::vector<double> I = pixels(w / 4, phase, R);
        for (int i = 0; i < 2 * R + 1; ++i) {
          const double step = 1e-6 * std::min(1.0, I[i]);
          if (!(step > 0)) continue;
          std::vector<double> J = I;
          J[i] = I[i] + step;
          const double xp = detect_t(d, J, h);
          J[i] = I[i] - step;
          const double xm = detect_t(d, J, h);
          if (std::isnan(xp) || std::isnan(xm)) continue;
          const double g = (xp - xm) / (2 * step);
          shot += g * g * I[i] / kN;
        }
      }
      CAPTURE(to_string(d));
      CAPTURE(w);
      const double lib = peak_noise_sigma_px(d, w, PeakNoise{1.0, 1.0}), mine = std::sqrt(shot);
      CAPTURE(lib);
      CAPTURE(mine);
      CHECK(std::abs(lib / mine - 1) < 0.03);
      const double white = peak_noise_sigma_px(d, w, 1.0);
      CHECK(lib < white);
      const double mixed = peak_noise_sigma_px(d, w, PeakNoise{1.0, 0.3});
      CHECK(mixed * mixed == doctest::Approx(0.7 * white * white + 0.3 * lib * lib).epsilon(1e-12).scale(0));
    }
}

TEST_CASE("peak detectors: the parts of sigma_v, the noise's scaling and the Cramer-Rao floor") {
  for (PeakDetector d : {PeakDetector::centre_of_gravity, PeakDetector::zero_crossing})
    for (double w : {0.5, 1.0, 3.0, 8.0}) {
      // sigma_v^2 = bias_rms^2 + noise^2 from snr 100 up (below it the Monte Carlo's ratio to
      // this, within 15 % of 1 at w 0.5-8 px), the noise part as 1 / snr
      const double b = peak_bias_rms_px(d, w), n = peak_noise_sigma_px(d, w, 200);
      CHECK(peak_sigma_v_px(d, w, 200) == doctest::Approx(std::hypot(b, n)).epsilon(1e-12).scale(0));
      CHECK(peak_noise_sigma_px(d, w, 2000) == doctest::Approx(n / 10).epsilon(1e-12).scale(0));
      const double fo = std::hypot(b, 2.0 * n);  // at snr 100
      CHECK(std::abs(peak_sigma_v_px(d, w, 100) / fo - 1) < 1e-12);
      const double fo20 = std::hypot(b, 10 * n);
      CHECK(std::abs(peak_sigma_v_px(d, w, 20) / fo20 - 1) < 0.15);
    }
  // A wide line: the 3-point fit's noise at a centred phase is s'^2 e^(1 / 2 s'^2) / (sqrt 2 snr)
  // (the log-parabola's first-order propagation) with s'^2 = s^2 + 1/12 the pixel-integrated
  // line's variance; over the phase it is larger (the three pixels off-centre), by 1.0-1.5.
  const double sp2 = 100.0 / 16 + 1.0 / 12;
  const double centred = sp2 * std::exp(0.5 / sp2) / std::sqrt(2.0);
  CHECK(peak_noise_sigma_px(PeakDetector::gaussian_fit, 10, 1) > centred);
  CHECK(peak_noise_sigma_px(PeakDetector::gaussian_fit, 10, 1) < 1.5 * centred);
  // The Cramer-Rao bound at s = 1: sqrt(2 / sqrt pi) = 1.06225; the noise parts stay above it
  CHECK(peak_sigma_v_crb_px(4, 1) == doctest::Approx(1.06225).epsilon(1e-5).scale(0));
  for (double w = 2; w <= 10; w += 0.5) {
    CHECK(peak_noise_sigma_px(PeakDetector::gaussian_fit, w, 50) > peak_sigma_v_crb_px(w, 50));
    CHECK(peak_noise_sigma_px(PeakDetector::zero_crossing, w, 50) > peak_sigma_v_crb_px(w, 50));
    CHECK(peak_noise_sigma_px(PeakDetector::centre_of_gravity, w, 50) > peak_sigma_v_crb_px(w, 50));
  }
  // Narrower than the model's floor: as the floor
  CHECK(peak_sigma_v_px(PeakDetector::centre_of_gravity, 0.1, 70) == peak_sigma_v_px(PeakDetector::centre_of_gravity, kMinLineWidthPx, 70));
  CHECK(parse_peak_detector("gauss") == PeakDetector::gaussian_fit);
  CHECK_THROWS_AS(parse_peak_detector("max"), std::invalid_argument);
  CHECK_THROWS_AS(peak_sigma_v_px(PeakDetector::gaussian_fit, 0, 10), std::invalid_argument);
  CHECK_THROWS_AS(peak_sigma_v_px(PeakDetector::gaussian_fit, 4, 0), std::invalid_argument);
}

TEST_CASE("peak sigma_z: the triangulation model's height per row") {
  // sigma_v 0.1 px on the paper's example: ps_v = 6.6 * 150 / 50 / 1024 = 0.019336 mm; / sin 30
  const double ps_v = 6.6 * 150.0 / 50.0 / 1024.0;
  CHECK(peak_sigma_z_mm(0.1, ps_v, 30 * kDeg) == doctest::Approx(0.1 * ps_v / 0.5).epsilon(1e-14).scale(0));
  CHECK_THROWS_AS(peak_sigma_z_mm(0.1, ps_v, 0.0), std::invalid_argument);
}

TEST_CASE("the line's width: datasheet table and the width seen at an incidence") {
  const std::vector<std::pair<double, double>> t = {{100, 0.1}, {200, 0.2}, {400, 0.3}};
  CHECK(line_width_at_mm(0.15, {}, 300) == 0.15);
  CHECK(line_width_at_mm(0.15, t, 50) == 0.1);
  CHECK(line_width_at_mm(0.15, t, 300) == doctest::Approx(0.25).epsilon(1e-14).scale(0));
  CHECK(line_width_at_mm(0.15, t, 900) == 0.3);
  CHECK_THROWS_AS(line_width_at_mm(0.15, {{200, 0.1}, {100, 0.2}}, 150), std::invalid_argument);
  // w cos(theta) on a horizontal plate; cos 50 / cos 20 = 0.684040 at theta 30, i 20; edge on at 90
  CHECK(line_width_seen_mm(0.2, 30 * kDeg) == doctest::Approx(0.2 * std::cos(30 * kDeg)).epsilon(1e-14).scale(0));
  CHECK(line_width_seen_mm(1.0, 30 * kDeg, 20 * kDeg) == doctest::Approx(0.684040).epsilon(1e-5).scale(0));
  CHECK(line_width_seen_mm(1.0, 30 * kDeg, 60 * kDeg) == doctest::Approx(0.0).epsilon(1e-12));
  CHECK_THROWS_AS(line_width_seen_mm(1.0, 30 * kDeg, 90 * kDeg), std::invalid_argument);
}

// The Airy pattern's line-spread function (the PSF of a circular pupil integrated along the line),
// in units of lambda N on the sensor: the inverse transform of the incoherent OTF's section, the
// circular pupil's MTF 2/pi (acos nu - nu sqrt(1 - nu^2)) with nu the frequency over the cut-off
// 1 / (lambda N) (Goodman, Introduction to Fourier Optics, 3rd ed., eq. 6-32):
// L(y) = 2 int_0^1 MTF(nu) cos(2 pi nu y) dnu (midpoint rule, 4000 nodes; L(0) = 8 / (3 pi)).
double airy_lsf(double y) {
  constexpr int n = 4000;
  double s = 0;
  for (int i = 0; i < n; ++i) {
    const double nu = (i + 0.5) / n;
    s += 2 / std::numbers::pi * (std::acos(nu) - nu * std::sqrt(1 - nu * nu)) * std::cos(2 * std::numbers::pi * nu * y);
  }
  return 2 * s / n;
}

TEST_CASE("the lens' diffraction blur: 0.42 lambda N against a Gaussian fitted to the Airy line-spread function") {
  CHECK(airy_lsf(0) == doctest::Approx(8 / (3 * std::numbers::pi)).epsilon(1e-6).scale(0));
  // Least squares of A exp(-y^2 / 2 s^2) to L over |y| <= 2 lambda N (the core and the first two
  // rings; symmetric, so y >= 0), A in closed form for each s, s by a grid of 1e-4: measured
  // 0.4184 (0.4171 over |y| <= 1.22, the first dark ring), within 1 % of the 0.42 the model takes.
  std::vector<double> y, L;
  for (int i = 0; i <= 400; ++i) y.push_back(2.0 * i / 400), L.push_back(airy_lsf(y.back()));
  double best_s = 0, best_e = 1e300;
  for (double s = 0.30; s < 0.60; s += 1e-4) {
    double gg = 0, gl = 0;
    std::vector<double> g(y.size());
    for (std::size_t i = 0; i < y.size(); ++i) g[i] = std::exp(-y[i] * y[i] / (2 * s * s)), gg += g[i] * g[i], gl += g[i] * L[i];
    double e = 0;
    for (std::size_t i = 0; i < y.size(); ++i) e += (gl / gg * g[i] - L[i]) * (gl / gg * g[i] - L[i]);
    if (e < best_e) best_e = e, best_s = s;
  }
  CAPTURE(best_s);
  CHECK(std::abs(best_s / kAiryGaussSigmaPerLambdaN - 1) < 0.01);
  // By hand: 660 nm, N 8, 5 um pixels: sigma = 0.42 x 0.66 x 8 / 5 = 0.44352 px, the 1/e^2 full
  // width 4 sigma = 1.77408 px; the blade's E55 at N 4 (9.5 um): 1.68 x 0.66 x 4 / 9.5 = 0.466863 px.
  CHECK(diffraction_sigma_px(660, 8, 5) == doctest::Approx(0.44352).epsilon(1e-12).scale(0));
  CHECK(diffraction_width_px(660, 8, 5) == doctest::Approx(1.77408).epsilon(1e-12).scale(0));
  CHECK(diffraction_width_px(660, 4, 9.5) == doctest::Approx(1.68 * 0.66 * 4 / 9.5).epsilon(1e-12).scale(0));
  CHECK_THROWS_AS(diffraction_width_px(0, 8, 5), std::invalid_argument);
  CHECK_THROWS_AS(diffraction_width_px(660, -1, 5), std::invalid_argument);
  CHECK_THROWS_AS(diffraction_width_px(660, 8, 0), std::invalid_argument);
  // The width seen: the variances of the two Gaussians add (3-4-5), the floor below kMinLineWidthPx,
  // no blur leaves the geometric width.
  CHECK(line_width_on_sensor_px(3, 4) == doctest::Approx(5).epsilon(1e-15).scale(0));
  CHECK(line_width_on_sensor_px(1.33, 0) == 1.33);
  CHECK(line_width_on_sensor_px(0.1, 0) == kMinLineWidthPx);
  CHECK(line_width_on_sensor_px(0, 1.77408) == 1.77408);
  CHECK_THROWS_AS(line_width_on_sensor_px(-1, 1), std::invalid_argument);
  CHECK_THROWS_AS(line_width_on_sensor_px(1, std::nan("")), std::invalid_argument);
}

TEST_CASE("the blur circle's Gaussian equivalent: a uniform disc of diameter c has sigma c / 4 across the line") {
  // The disc's line-spread function (the disc integrated along the line) is the half-ellipse
  // sqrt(R^2 - y^2), R = c / 2; its variance, integrated here by the midpoint rule, is R^2 / 4, so
  // sigma = c / 4 and the Gaussian's 1/e^2 full width 4 sigma = c, what line_width_on_sensor_px
  // takes the defocus as.
  const double c = 2.6, R = c / 2;
  double m0 = 0, m2 = 0;
  constexpr int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double y = -R + (i + 0.5) * 2 * R / n, l = std::sqrt(R * R - y * y);
    m0 += l, m2 += y * y * l;
  }
  const double sigma = std::sqrt(m2 / m0);
  CHECK(sigma == doctest::Approx(c / 4).epsilon(1e-6).scale(0));
  CHECK(line_width_on_sensor_px(0, 0, c) == doctest::Approx(4 * sigma).epsilon(1e-6).scale(0));
  // the three in quadrature: 2^2 + (3^2 + 6^2) = 7^2
  CHECK(line_width_on_sensor_px(2, 3, 6) == doctest::Approx(7).epsilon(1e-15).scale(0));
  CHECK(line_width_on_sensor_px(1.5, 0.5, 0) == line_width_on_sensor_px(1.5, 0.5));
  CHECK_THROWS_AS(line_width_on_sensor_px(1, 1, -1), std::invalid_argument);
}

TEST_CASE("light budget snr and the binding limit") {
  // 0.5 x 10 000 e- = 5000 e-: 5000 / sqrt(5000 + 100) = 70.0140
  CHECK(snr_from_light_budget({}) == doctest::Approx(70.0140).epsilon(1e-5).scale(0));
  CHECK(snr_from_light_budget({20000, 0, 1.0}) == doctest::Approx(std::sqrt(20000.0)).epsilon(1e-14).scale(0));
  CHECK_THROWS_AS(snr_from_light_budget({10000, 10, 1.5}), std::invalid_argument);
  CHECK(binding_limit(0.04, 0.01, 0.02) == BindingLimit::pixel);
  CHECK(binding_limit(0.01, 0.03, 0.02) == BindingLimit::peak);
  CHECK(binding_limit(0.01, 0.001, 0.02) == BindingLimit::speckle);
  CHECK(to_string(BindingLimit::speckle) == "speckle");
}

TEST_CASE("working point: the line width that would leave the peak detector its least sigma_v") {
  // The blade's Ranger E55 design (lts-design --part examples/blade.obj --pz 0.02): f 16 mm at
  // 287.5 mm, tilt 31.29 deg, 9.5 um pixels, the 3D PRO's 0.25 mm line seen 0.25 cos(beta) / ps_v
  // = 1.33 px wide; snr 70 (the default light budget), centre of gravity. The best width is the least sigma_v over a grid 25 times finer
  // than working_point_noise's, searched here (within the coarse grid's step); the width at the part
  // is w_px ps_v / cos(beta) (a flat part seen at the tilt, line_width_seen_mm), its sigma_z
  // sigma_v ps_v / sin(beta).
  WorkingPointNoiseInputs in;
  in.f_mm = 16;
  in.d_mm = 287.5;
  in.beta_deg = 31.29;
  in.ps_v_mm = 9.5e-3 * (287.5 - 16) / 16;
  in.ps_z_mm = 0.0199;
  in.line_width_mm = 0.25;
  in.snr = 70;
  const WorkingPointNoise r = working_point_noise(in);
  REQUIRE(r.best_line_width_px);
  REQUIRE(r.peak_sigma_v_px);
  CHECK(*r.line_width_px == doctest::Approx(0.25 * std::cos(31.29 * kDeg) / in.ps_v_mm).epsilon(1e-12).scale(0));
  CHECK(*r.line_width_px == doctest::Approx(1.33).epsilon(0.01).scale(0));
  double fine_w = 0, fine_sv = 1e300;
  for (int i = 0; i <= 2200; ++i) {
    const double w = 1.0 + 0.005 * i;
    const double sv = peak_sigma_v_px(PeakDetector::centre_of_gravity, w, 70);
    if (sv < fine_sv) fine_sv = sv, fine_w = w;
  }
  CAPTURE(fine_w);
  CAPTURE(*r.best_line_width_px);
  CHECK(std::abs(*r.best_line_width_px - fine_w) <= 0.125);
  CHECK(*r.best_peak_sigma_v_px >= fine_sv * (1 - 1e-12));
  CHECK(*r.best_peak_sigma_v_px <= fine_sv * 1.02);
  CHECK(*r.best_peak_sigma_v_px < 0.5 * *r.peak_sigma_v_px);  // the 1.33 px line locks to the pixels
  const double beta = 31.29 * kDeg;
  CHECK(*r.best_line_width_mm == doctest::Approx(*r.best_line_width_px * in.ps_v_mm / std::cos(beta)).epsilon(1e-12).scale(0));
  CHECK(*r.best_peak_sigma_z_mm == doctest::Approx(*r.best_peak_sigma_v_px * in.ps_v_mm / std::sin(beta)).epsilon(1e-12).scale(0));
}

TEST_CASE("working point: the lens' diffraction blur widens the line seen, and the best width is searched with it") {
  // The same E55 design at N 8 with its 9.5 um pixels, focused at its standoff (m = 16 / 271.5):
  // the working F-number N_w = 8 x 287.5 / 271.5 = 8.471455, the blur 1.68 x 0.66 x N_w / 9.5 =
  // 0.988753 px (1/e^2 full width, 660 nm; 0.933726 px at N itself), the 1.3253 px line seen
  // sqrt(1.3253^2 + 0.98875^2) = 1.6535 px wide; the best width searched here over a fine grid of
  // geometric widths, each seen with the blur.
  WorkingPointNoiseInputs in;
  in.f_mm = 16;
  in.d_mm = 287.5;
  in.beta_deg = 31.29;
  in.ps_v_mm = 9.5e-3 * (287.5 - 16) / 16;
  in.ps_z_mm = 0.0199;
  in.line_width_mm = 0.25;
  in.snr = 70;
  in.wavelength_nm = 660;
  in.f_number = 8;
  const WorkingPointNoise flat = working_point_noise(in);  // no pixel: no blur (as before)
  CHECK_FALSE(flat.blur_width_px);
  in.pixel_um = 9.5;
  const WorkingPointNoise r = working_point_noise(in);
  const double beta = 31.29 * kDeg;
  const double n_w = 8 * 287.5 / 271.5;
  const double geom = 0.25 * std::cos(beta) / in.ps_v_mm, blur = 1.68 * 0.66 * n_w / 9.5;
  REQUIRE(r.blur_width_px);
  REQUIRE(r.blur_working_f_number);
  CHECK(*r.blur_working_f_number == doctest::Approx(n_w).epsilon(1e-14).scale(0));
  CHECK(*r.blur_width_px == doctest::Approx(0.988753).epsilon(1e-6).scale(0));
  CHECK(*r.blur_width_px == doctest::Approx(blur).epsilon(1e-12).scale(0));
  CHECK(*r.geometric_line_width_px == doctest::Approx(geom).epsilon(1e-12).scale(0));
  CHECK(*flat.line_width_px == doctest::Approx(geom).epsilon(1e-12).scale(0));
  CHECK(*r.line_width_px == doctest::Approx(std::sqrt(geom * geom + blur * blur)).epsilon(1e-12).scale(0));
  CHECK(*r.line_width_px == doctest::Approx(1.6535).epsilon(1e-4).scale(0));
  CHECK(*r.peak_sigma_v_px == doctest::Approx(peak_sigma_v_px(PeakDetector::centre_of_gravity, *r.line_width_px, 70))
                                  .epsilon(1e-12).scale(0));
  CHECK(*r.peak_sigma_v_px < *flat.peak_sigma_v_px);  // the blur unlocks the pixels a little
  double fine_g = 0, fine_sv = 1e300;
  for (int i = 0; i <= 2200; ++i) {
    const double g = 1.0 + 0.005 * i;
    const double sv = peak_sigma_v_px(PeakDetector::centre_of_gravity, std::hypot(g, blur), 70);
    if (sv < fine_sv) fine_sv = sv, fine_g = g;
  }
  CAPTURE(fine_g);
  CHECK(*r.best_peak_sigma_v_px >= fine_sv * (1 - 1e-12));
  CHECK(*r.best_peak_sigma_v_px <= fine_sv * 1.02);
  // the width seen includes the blur; the width at the part is the geometric one's
  const double best_g = *r.best_line_width_mm * std::cos(beta) / in.ps_v_mm;
  CHECK(std::abs(best_g - fine_g) <= 0.125);
  CHECK(*r.best_line_width_px == doctest::Approx(std::sqrt(best_g * best_g + blur * blur)).epsilon(1e-9).scale(0));
}

TEST_CASE("working point: the diffraction blur at the working F-number N (1 + m) of the lens' focus") {
  // The plate's camera (examples/plate_flatness.toml): f 16 mm at 320 mm, 4.8 um pixels, 660 nm.
  // Focused at the working point: m = 16 / 304, N_w = N x 320 / 304; at N 8 the blur is
  // 1.68 x 0.66 x 8.4210526 / 4.8 = 1.9452632 px against 1.848 px at N itself (+5.26 %), at the
  // lens' widest N 1.4: 0.3404211 px. A focus elsewhere (focus_mm) sets m: at 1000 mm,
  // m = 16 / 984, N_w = 8 x 1000 / 984 = 8.1300813.
  WorkingPointNoiseInputs in;
  in.f_mm = 16;
  in.d_mm = 320;
  in.beta_deg = 30;
  in.ps_v_mm = 4.8e-3 * (320 - 16) / 16;
  in.ps_z_mm = in.ps_v_mm / 0.5;
  in.line_width_mm = 0.1;
  in.snr = 70;
  in.wavelength_nm = 660;
  in.f_number = 8;
  in.pixel_um = 4.8;
  const WorkingPointNoise r = working_point_noise(in);
  REQUIRE(r.blur_width_px);
  CHECK(*r.blur_working_f_number == doctest::Approx(8.4210526315789474).epsilon(1e-14).scale(0));
  CHECK(*r.blur_width_px == doctest::Approx(1.9452631578947368).epsilon(1e-13).scale(0));
  CHECK(*r.blur_width_px > 1.05 * diffraction_width_px(660, 8, 4.8));  // not the lens' N
  const double geom = 0.1 * std::cos(30 * kDeg) / in.ps_v_mm;
  CHECK(*r.line_width_px == doctest::Approx(std::hypot(geom, 1.9452631578947368)).epsilon(1e-12).scale(0));
  in.f_number = 1.4;
  CHECK(*working_point_noise(in).blur_width_px == doctest::Approx(0.34042105263157896).epsilon(1e-13).scale(0));
  in.f_number = 8;
  in.focus_mm = 1000;
  CHECK(*working_point_noise(in).blur_working_f_number == doctest::Approx(8000.0 / 984).epsilon(1e-14).scale(0));
  in.focus_mm = 16;  // no real image
  CHECK_THROWS_AS(working_point_noise(in), std::invalid_argument);
}

TEST_CASE("PeakSigmaCurve: peak_sigma_v_px at one detector and snr, tabulated") {
  // Against the function itself at widths off the table's nodes (steps of 0.00317 px), for each
  // detector at snr 10, 70 and 1000: the interpolation's relative error, 99.9 % of widths within
  // 5e-4 and all within 1e-2 (measured at worst: 1.8e-4 and 7.9e-3, the centre of gravity at snr
  // 1000 near 11.74 px, whose bias ripples; 4096 nodes per octave of w^2. With 2048 the worst was
  // 1.0e-3 and 0.061, and these checks failed; the table of 1/1024 px steps in w before
  // 2026-12-22 gave 3.1e-4 and 4.0e-3, one of 1/64 px steps 0.056 and 0.52); wider than the
  // table, and at the floor, the function's own value.
  auto check_interpolation = [](const PeakSigmaCurve& curve, PeakDetector d, PeakNoise noise) {
    std::vector<double> err;
    for (int i = 0; 0.25 + 0.00317 * i < 16; ++i) {
      const double w = 0.25 + 0.00317 * i;
      err.push_back(std::abs(curve(w) / peak_sigma_v_px(d, w, noise) - 1));
    }
    std::sort(err.begin(), err.end());
    CHECK(err[err.size() * 999 / 1000] < 5e-4);
    CHECK(err.back() < 1e-2);
  };
  for (PeakDetector d : {PeakDetector::centre_of_gravity, PeakDetector::gaussian_fit, PeakDetector::zero_crossing}) {
    for (double snr : {10.0, 70.0, 1000.0}) {
      const PeakSigmaCurve curve(d, snr);
      CAPTURE(snr);
      check_interpolation(curve, d, PeakNoise{snr, 0});
      CHECK(curve(20.0) == peak_sigma_v_px(d, 20.0, snr));
      CHECK(curve(0.1) == peak_sigma_v_px(d, 0.1, snr));
      // Read at the width's square (the scan's way): on a node (u a power of 2 is one), the
      // function's own value; below the floor and NaN, the floor's; beyond the table, the function.
      CHECK(curve.sigma_at_width_squared(1.0) == peak_sigma_v_px(d, 1.0, snr));
      CHECK(curve.sigma_at_width_squared(9.0) == peak_sigma_v_px(d, 3.0, snr));  // 9 = 1.125 x 2^3, on a node
      CHECK(curve.sigma_at_width_squared(0.01) == peak_sigma_v_px(d, 0.25, snr));
      CHECK(curve.sigma_at_width_squared(std::nan("")) == peak_sigma_v_px(d, 0.25, snr));
      CHECK(curve.sigma_at_width_squared(400.0) == peak_sigma_v_px(d, 20.0, snr));
      CHECK(curve(2.7) == curve.sigma_at_width_squared(2.7 * 2.7));
    }
  }
  // Under shot and read noise (the default light budget: 5000 e, 10 e read noise): the same
  // interpolation against the function at that noise.
  const PeakNoise budget = peak_noise_from_light_budget({});
  CHECK(budget.snr == snr_from_light_budget({}));
  CHECK(budget.shot_fraction == doctest::Approx(5000.0 / 5100).epsilon(1e-12).scale(0));
  for (PeakDetector d : {PeakDetector::centre_of_gravity, PeakDetector::gaussian_fit, PeakDetector::zero_crossing}) {
    const PeakSigmaCurve curve(d, budget);
    check_interpolation(curve, d, budget);
    CHECK(curve(20.0) == peak_sigma_v_px(d, 20.0, budget));
  }
  CHECK_THROWS_AS(PeakSigmaCurve(PeakDetector::centre_of_gravity, PeakNoise{70, -0.1}), std::invalid_argument);
  const PeakSigmaCurve cog(PeakDetector::centre_of_gravity, 70);
  CHECK_THROWS_AS(cog(0.0), std::invalid_argument);
  CHECK_THROWS_AS(PeakSigmaCurve(PeakDetector::centre_of_gravity, 0.0), std::invalid_argument);
}
