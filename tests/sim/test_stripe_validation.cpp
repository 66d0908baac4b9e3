// Validation of the rendered stripe and the peak detectors on it (sim/stripe_image.hpp,
// calc/peak_detect.hpp): each detector's random error on rendered columns (shot noise, read noise,
// quantisation) against its first-order error propagation, written here from the detector's
// closed form (GUM, JCGM 100 eq. 10: sigma_c^2 = sum_i (dc/dI_i)^2 sigma_i^2 with independent
// pixels of variance sigma_i^2 = I_i + sigma_read^2 + q^2/12, I_i the noise-free pixel signal in
// electrons, q the quantisation step in electrons). Independent of the simulator's physics model.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <string>
#include <vector>

#include "lts/calc/peak_detect.hpp"
#include "lts/calc/stripe_noise.hpp"
#include "lts/sim/stripe_image.hpp"

using lts::calc::PeakDetector;

namespace {

double phi(double x) { return 0.5 * std::erfc(-x / std::numbers::sqrt2); }

// A sensor deep enough that only the noises above matter: 10^7 e full well, 24 bits (q = 0.6 e).
lts::sim::StripeCamera validation_sensor(double read_noise_e) {
  lts::sim::StripeCamera s;
  s.full_well_e = 1e7;
  s.bit_depth = 24;
  s.read_noise_e = read_noise_e;
  return s;
}

struct Column {
  std::vector<double> I;    // noise-free signal per pixel (e)
  std::vector<double> var;  // its variance (e^2)
};

// The noise-free pixel integrals of the profile over rows [first, first + n), and their variances.
Column noise_free(const lts::sim::ColumnProfile& p, const lts::sim::StripeCamera& s, int first, int n) {
  Column c;
  const double amp = p.peak_e * std::sqrt(2 * std::numbers::pi) * p.sigma_px;
  const double q_e = s.full_well_e / (std::ldexp(1.0, s.bit_depth) - 1);
  for (int j = 0; j < n; ++j) {
    const double r = first + j;
    const double I = amp * (phi((r + 0.5 - p.v_px) / p.sigma_px) - phi((r - 0.5 - p.v_px) / p.sigma_px));
    c.I.push_back(I);
    c.var.push_back(I + s.read_noise_e * s.read_noise_e + q_e * q_e / 12);
  }
  return c;
}

// Centre of gravity with threshold T = f max I over the run above T: c = sum i w_i / W, w_i = I_i - T.
// dc/dI_i = (i - c) / W for the run's pixels; T moves with the maximum pixel m: dc/dT = n (c - i_bar) / W
// (n pixels in the run, i_bar their mean index), so dc/dI_m gains f n (c - i_bar) / W.
double sigma_cog(const Column& c, double f) {
  std::size_t m = 0;
  for (std::size_t i = 1; i < c.I.size(); ++i)
    if (c.I[i] > c.I[m]) m = i;
  const double T = f * c.I[m];
  std::size_t lo = m, hi = m;
  while (lo > 0 && c.I[lo - 1] > T) --lo;
  while (hi + 1 < c.I.size() && c.I[hi + 1] > T) ++hi;
  double W = 0, Wi = 0, isum = 0;
  for (std::size_t i = lo; i <= hi; ++i) W += c.I[i] - T, Wi += (c.I[i] - T) * i, isum += i;
  const double cc = Wi / W, n = hi - lo + 1.0, ibar = isum / n;
  double var = 0;
  for (std::size_t i = lo; i <= hi; ++i) {
    double d = (i - cc) / W;
    if (i == m) d += f * n * (cc - ibar) / W;
    var += d * d * c.var[i];
  }
  return std::sqrt(var);
}

// 3-point Gaussian fit c = m + N / (2 D), N = l- - l+, D = l- - 2 l0 + l+, l = ln I:
// dc/dl- = (D - N) / (2 D^2), dc/dl0 = N / D^2, dc/dl+ = -(D + N) / (2 D^2), and dl = dI / I.
double sigma_gauss(const Column& c) {
  std::size_t m = 0;
  for (std::size_t i = 1; i < c.I.size(); ++i)
    if (c.I[i] > c.I[m]) m = i;
  const double lm = std::log(c.I[m - 1]), l0 = std::log(c.I[m]), lp = std::log(c.I[m + 1]);
  const double N = lm - lp, D = lm - 2 * l0 + lp;
  const double gm = (D - N) / (2 * D * D), g0 = N / (D * D), gp = -(D + N) / (2 * D * D);
  return std::sqrt(gm * gm * c.var[m - 1] / (c.I[m - 1] * c.I[m - 1]) + g0 * g0 * c.var[m] / (c.I[m] * c.I[m]) +
                   gp * gp * c.var[m + 1] / (c.I[m + 1] * c.I[m + 1]));
}

// Zero-crossing on the box-smoothed column S (2 h + 1 pixels): x = k + 1/2 + d0 / (d0 - d1),
// d0 = S_{k+1} - S_k, d1 = S_{k+2} - S_{k+1}; dx/dd0 = -d1 / (d0 - d1)^2, dx/dd1 = d0 / (d0 - d1)^2,
// and dS_j/dI_i = 1 / (2 h + 1) for |i - j| <= h (away from the ends).
double sigma_zero(const Column& c, int h) {
  const int n = static_cast<int>(c.I.size());
  auto S = [&](int j) {
    double s = 0;
    for (int i = j - h; i <= j + h; ++i) s += c.I[i];
    return s / (2 * h + 1);
  };
  int m = h;
  for (int j = h; j < n - h; ++j)
    if (S(j) > S(m)) m = j;
  const int k = S(m - 1) < S(m) && S(m + 1) <= S(m) && (S(m + 1) - S(m)) <= 0 && (S(m) - S(m - 1)) > 0 &&
                        std::abs((S(m) - S(m - 1)) / ((S(m) - S(m - 1)) - (S(m + 1) - S(m))) - 0.5) <= 0.5
                    ? m - 1
                    : m;
  const double d0 = S(k + 1) - S(k), d1 = S(k + 2) - S(k + 1);
  const double a0 = -d1 / ((d0 - d1) * (d0 - d1)), a1 = d0 / ((d0 - d1) * (d0 - d1));
  double var = 0;
  for (int i = 0; i < n; ++i) {
    auto in = [&](int j) { return std::abs(i - j) <= h ? 1.0 / (2 * h + 1) : 0.0; };
    const double g = a0 * (in(k + 1) - in(k)) + a1 * (in(k + 2) - in(k + 1));
    var += g * g * c.var[i];
  }
  return std::sqrt(var);
}

// The detector's RMS error (detected - true v) over `columns` rendered columns of a line of 1/e^2
// width width_px whose centred brightest pixel holds a_e electrons, at sub-pixel phases spread
// uniformly (the golden-ratio sequence), noise seeded by seed; n_out the columns with a peak.
double rendered_rms_px(PeakDetector det, double width_px, double a_e, const lts::sim::StripeCamera& sensor,
                       std::uint64_t seed, int columns, int& n_out) {
  const double s = width_px / 4;
  const lts::calc::PeakOptions po = lts::calc::peak_options_for_line(s);
  const int half = static_cast<int>(std::ceil(4 * s)) + 4;
  const lts::sim::RowWindow w{40 - half, 2 * half + 1};
  std::vector<double> col(static_cast<std::size_t>(w.count));
  double se = 0;
  int n = 0;
  for (int t = 0; t < columns; ++t) {
    lts::sim::ColumnProfile p;
    p.sigma_px = s;
    p.v_px = 40 + std::fmod(0.6180339887498949 * t, 1.0) - 0.5;
    p.peak_e = a_e / (std::sqrt(2 * std::numbers::pi) * s * (2 * phi(0.5 / s) - 1));
    lts::sim::render_column(p, sensor, w, seed, static_cast<std::uint64_t>(t), col);
    if (const auto x = lts::calc::detect_peak(det, col, po)) {
      const double e = w.first + *x - p.v_px;
      se += e * e;
      ++n;
    }
  }
  n_out = n;
  return std::sqrt(se / n);
}

}  // namespace

TEST_CASE("peak detectors on rendered columns: random error against the error propagation of each") {
  // Line widths (1/e^2 full width = 4 sigma) of 2, 4, 6 and 10 px; SNR = I_peak / sigma(I_peak) of
  // 10, 100 and 1000 with 2 e read noise. The line's sub-pixel phase matters (which pixels pass the
  // threshold, which is the maximum), so the comparison is over 10 phases across a pixel: the
  // pooled variance of the detected centre about its mean at each phase against the mean of the
  // propagated variances. At a phase where a pixel sits on the threshold or two pixels tie for the
  // maximum the first-order propagation does not hold; over the phases those are a small part.
  const double read_e = 2;
  const auto sensor = validation_sensor(read_e);
  constexpr int kPhases = 10, kTrials = 400;
  const PeakDetector dets[3] = {PeakDetector::centre_of_gravity, PeakDetector::gaussian_fit, PeakDetector::zero_crossing};
  for (double width_px : {2.0, 4.0, 6.0, 10.0})
    for (double snr : {10.0, 100.0, 1000.0}) {
      const double s = width_px / 4;
      // I_peak / sqrt(I_peak + r^2) = snr.
      const double i_peak = 0.5 * (snr * snr + std::sqrt(snr * snr * snr * snr + 4 * snr * snr * read_e * read_e));
      const int h = static_cast<int>(std::lround(0.5 * s));  // as lts-sim's zero-crossing
      lts::calc::PeakOptions po;
      po.zero_smooth_half_width = h;
      const lts::sim::RowWindow w{40 - 20, 41};
      for (int d = 0; d < 3; ++d) {
        double expected_var = 0, ss = 0;
        int n = 0;
        std::vector<double> col(static_cast<std::size_t>(w.count));
        for (int k = 0; k < kPhases; ++k) {
          lts::sim::ColumnProfile p;
          p.sigma_px = s;
          p.v_px = 40 + (k + 0.5) / kPhases - 0.5;
          // The brightest pixel's integral is i_peak for a centred line: peak_e sqrt(2 pi) s (2 Phi(1/(2s)) - 1).
          p.peak_e = i_peak / (std::sqrt(2 * std::numbers::pi) * s * (2 * phi(0.5 / s) - 1));
          const Column nf = noise_free(p, sensor, w.first, w.count);
          const double e = d == 0 ? sigma_cog(nf, po.cog_threshold_fraction) : d == 1 ? sigma_gauss(nf) : sigma_zero(nf, h);
          expected_var += e * e / kPhases;
          std::vector<double> c;
          for (int t = 0; t < kTrials; ++t) {
            lts::sim::render_column(p, sensor, w, 12345 + d, static_cast<std::uint64_t>(k * kTrials + t), col);
            if (const auto x = lts::calc::detect_peak(dets[d], col, po)) c.push_back(*x);
          }
          double mean = 0;
          for (double x : c) mean += x / c.size();
          for (double x : c) ss += (x - mean) * (x - mean);
          n += static_cast<int>(c.size()) - 1;
        }
        const double sd = std::sqrt(ss / n), expected = std::sqrt(expected_var);
        CAPTURE(width_px);
        CAPTURE(snr);
        CAPTURE(d);
        CAPTURE(sd);
        CAPTURE(expected);
        // A column without a usable peak: the 3-point fit needs its three pixels > 0, which at SNR 10
        // on a 2 px line (neighbours at a few e) fails in about 3 % of the columns.
        CHECK(n >= kPhases * (kTrials * 95 / 100 - 1));
        CHECK(std::abs(sd / expected - 1) < 0.20);
        if (std::getenv("LTS_PRINT_VALIDATION"))
          std::printf("width %4.1f px  snr %6.0f  detector %d  sd %.6f  expected %.6f  ratio %.3f\n", width_px, snr, d,
                      sd, expected, sd / expected);
      }
    }
}

TEST_CASE("peak detectors on rendered columns: sigma_v of a point of unknown phase against calc::peak_sigma_v_px") {
  // The physics model's sigma_v (calc/stripe_noise.hpp: the bias over a uniform sub-pixel phase and
  // the noise, white at A / snr with A the centred line's brightest pixel) against the detectors run
  // on columns the renderer draws (pixel integrals of fill factor 1, Poisson shot noise, Gaussian
  // read noise, clipping at 0 and the full well, quantisation), at phases spread uniformly over a
  // pixel (the golden-ratio sequence) and independent noise draws: the RMS of detected - true over
  // the columns with a peak, within 20 % over widths 0.5-10 px and snr 10-1000. The sensor's read
  // noise is set so that the brightest pixel's noise is A / snr with shot noise under 1 % of its
  // variance (the model's white noise); 10^12 e full well and 40 bits keep clipping and the
  // quantisation step (0.9 e) out of it. 3000 columns a cell: the RMS to about 2 %.
  // With the model before the bias was in it (sigma_v the noise of a centred line alone, and a
  // 1 px floor) this fails at 93 of the 108 cells (e.g. the centre of gravity at w = 1 px, snr
  // 1000: 0.0014 px against a rendered 0.22 px).
  const double a_e = 1e8;  // the centred line's brightest pixel, electrons
  const PeakDetector dets[3] = {PeakDetector::centre_of_gravity, PeakDetector::gaussian_fit, PeakDetector::zero_crossing};
  constexpr int kColumns = 3000;
  double worst = 0;
  for (double snr : {10.0, 30.0, 100.0, 1000.0}) {
    lts::sim::StripeCamera sensor;
    sensor.full_well_e = 1e12;
    sensor.bit_depth = 40;
    sensor.read_noise_e = std::sqrt((a_e / snr) * (a_e / snr) - a_e);
    for (double width_px : {0.5, 0.7, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 10.0})
      for (int d = 0; d < 3; ++d) {
        int n = 0;
        const double rendered = rendered_rms_px(dets[d], width_px, a_e, sensor, 777 + d, kColumns, n);
        const double model = lts::calc::peak_sigma_v_px(dets[d], width_px, snr);
        CAPTURE(width_px);
        CAPTURE(snr);
        CAPTURE(lts::calc::to_string(dets[d]));
        CAPTURE(rendered);
        CAPTURE(model);
        CAPTURE(n);
        REQUIRE(n >= kColumns / 4);  // the 3-point fit misses most columns of the narrowest lines at low snr
        CHECK(std::abs(model / rendered - 1) < 0.20);
        worst = std::max(worst, std::abs(model / rendered - 1));
        if (std::getenv("LTS_PRINT_VALIDATION"))
          std::printf("sigma_v: width %4.1f px  snr %6.0f  %-5s  rendered %.5f  model %.5f  ratio %.3f  detected %d\n",
                      width_px, snr, std::string(lts::calc::to_string(dets[d])).c_str(), rendered, model,
                      model / rendered, n);
      }
  }
  MESSAGE("worst |model / rendered - 1| = " << worst);
}

TEST_CASE("peak detectors on rendered columns under shot and read noise: sigma_v against calc::peak_sigma_v_px") {
  // The model under signal-dependent noise (calc::PeakNoise: pixel variance S_i + r^2 electrons)
  // against the detectors on columns the renderer draws with a real sensor's noise: Poisson shot
  // noise of each pixel's signal and Gaussian read noise r of 2 e (shot-limited: shot fraction
  // 0.96-1) and 20 e (0.2-1), the brightest pixel's signal A_e set so that A_e / sqrt(A_e + r^2)
  // is the snr (10 .. 1000: A_e 104 .. 10^6 e). A full well of 2^42 e at 50 bits makes the
  // quantisation step 1/256 e, out of it (and nothing clips): the model has no quantisation. (With
  // 1 e steps, integer electrons, the 3-point fit on lines of 0.5-1 px at r = 2 e leaves up to 17 %
  // less than the model: a neighbour of a few electrons rounded to 0 drops the column instead of
  // feeding a near-zero logarithm to the fit.) The same cells, phases and statistics as the white
  // case above; within 20 % (measured: 8.8 %, the 3-point fit at w = 0.5 px, snr 1000, r = 20 e,
  // where the model's own Monte Carlo of 2048 columns is 6 % below a 200 000-column one; every
  // other cell within 4.8 %). With the white model at the same snr (LTS_VALIDATION_WHITE=1: the
  // shot fraction 0) 45 of the 216 cells fail, by up to 4.2 times (the 3-point fit at w = 0.5 px,
  // snr 1000, r = 20 e: 0.079 px against a rendered 0.019 px; at 0.7 px, snr 30, r = 2 e: 0.134
  // against 0.040 px).
  const PeakDetector dets[3] = {PeakDetector::centre_of_gravity, PeakDetector::gaussian_fit, PeakDetector::zero_crossing};
  constexpr int kColumns = 3000;
  const bool white = std::getenv("LTS_VALIDATION_WHITE") != nullptr;  // the check of the check: the white model
  double worst = 0;
  int failing = 0;
  for (double read_e : {2.0, 20.0})
    for (double snr : {10.0, 30.0, 100.0, 1000.0}) {
      lts::sim::StripeCamera sensor;
      sensor.full_well_e = std::ldexp(1.0, 42);
      sensor.bit_depth = 50;
      sensor.read_noise_e = read_e;
      const double r2 = read_e * read_e;
      const double a_e = 0.5 * (snr * snr + std::sqrt(snr * snr * snr * snr + 4 * snr * snr * r2));
      const lts::calc::PeakNoise noise = white ? lts::calc::PeakNoise{snr, 0.0}
                                               : lts::calc::peak_noise_from_electrons(a_e, std::sqrt(r2));
      REQUIRE(std::abs(noise.snr / snr - 1) < 1e-12);
      for (double width_px : {0.5, 0.7, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 10.0})
        for (int d = 0; d < 3; ++d) {
          int n = 0;
          const double rendered = rendered_rms_px(dets[d], width_px, a_e, sensor, 4242 + d, kColumns, n);
          const double model = lts::calc::peak_sigma_v_px(dets[d], width_px, noise);
          CAPTURE(read_e);
          CAPTURE(width_px);
          CAPTURE(snr);
          CAPTURE(noise.shot_fraction);
          CAPTURE(lts::calc::to_string(dets[d]));
          CAPTURE(rendered);
          CAPTURE(model);
          CAPTURE(n);
          REQUIRE(n >= kColumns / 4);
          CHECK(std::abs(model / rendered - 1) < 0.20);
          worst = std::max(worst, std::abs(model / rendered - 1));
          failing += std::abs(model / rendered - 1) >= 0.20;
          if (std::getenv("LTS_PRINT_VALIDATION"))
            std::printf("shot: r %4.1f e  width %4.1f px  snr %6.0f  f %.3f  %-5s  rendered %.5f  model %.5f  ratio %.3f  detected %d\n",
                        read_e, width_px, snr, noise.shot_fraction, std::string(lts::calc::to_string(dets[d])).c_str(),
                        rendered, model, model / rendered, n);
        }
    }
  MESSAGE("worst |model / rendered - 1| = " << worst << ", cells at 20 % or more: " << failing);
}
