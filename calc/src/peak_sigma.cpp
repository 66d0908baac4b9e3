// The sub-pixel peak detectors' error on a pixel-integrated Gaussian line: the bias over the
// sub-pixel phase (pixel locking) and the noise (stripe_noise.hpp; DESIGN.md "Stripe noise from
// physics"). Fisher & Naidu, "A comparison of algorithms for subpixel peak detection", in Sanz (ed.),
// Image Technology, Springer 1996: the detectors' systematic error depends on the phase and the
// line's width and is largest below about 2 px; their analysis is for point-sampled lines, so the
// figures here are computed for the pixel integrals the renderer makes, by running the detectors of
// peak_detect.cpp themselves (no closed form covers the threshold centre of gravity's run of
// pixels or the box-filtered zero crossing at every phase).
//
// Written here, not taken from a library: it is a quadrature over the phase of this project's own
// detectors (Eigen, Boost and the others in the brief have no such model).
#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <numbers>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include "lts/calc/stripe_noise.hpp"

namespace lts::calc {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kPhases = 64;  // midpoints over [-1/2, 1/2): the phase quadrature

double checked_width(double w) {
  if (!std::isfinite(w) || w <= 0) throw std::invalid_argument("line_width_px must be a finite positive number");
  return std::max(w, kMinLineWidthPx);
}

// The standard normal's upper tail Q(x) = 1 - Phi(x), accurate in both tails through erfc.
double upper_tail(double x) { return 0.5 * std::erfc(x / std::numbers::sqrt2); }

// The noise-free column k = -R..R (index k + R) of a line of sigma s at phase, in units of A (the
// brightest pixel's signal when the line is centred: 1 - 2 Q(1 / (2 s))): the pixel [k - 1/2,
// k + 1/2]'s share of a unit-integral Gaussian, formed from the upper tails of its edges on the
// side away from the centre, so that neither tail loses its digits to a difference of numbers
// near 1 (each edge's tail computed once).
void line_pixels(double s, double phase, int R, std::vector<double>& I) {
  const double a = 1.0 - 2.0 * upper_tail(0.5 / s);
  I.resize(static_cast<std::size_t>(2 * R + 1));
  double q_lo = upper_tail(std::abs(-R - 0.5 - phase) / s);  // the tail beyond the left edge's distance
  for (int k = -R; k <= R; ++k) {
    const double lo = (k - 0.5 - phase) / s, hi = (k + 0.5 - phase) / s;
    const double q_hi = upper_tail(std::abs(hi));
    double v;
    if (lo >= 0) v = q_lo - q_hi;        // right of the centre: Q(lo) - Q(hi)
    else if (hi <= 0) v = q_hi - q_lo;   // left: Phi(hi) - Phi(lo) = Q(-hi) - Q(-lo)
    else v = 1.0 - q_lo - q_hi;          // straddling: 1 - Phi(lo) - Q(hi)
    I[static_cast<std::size_t>(k + R)] = v / a;
    q_lo = q_hi;
  }
}

// The detector's centre relative to pixel 0 (NaN: no peak).
double detect(PeakDetector d, const std::vector<double>& I, int R, const PeakOptions& po) {
  const auto x = detect_peak(d, I, po);
  return x ? *x - R : kNaN;
}

// The first-order tables over the width. The zero crossing's box filter half-width
// h = round(w / 8) (peak_options_for_line) jumps at w = 4, 12, 20 px: one segment per h, each with
// log-spaced nodes from its lower end to its upper end inclusive, evaluated with its own h, so no
// interpolation crosses a jump. The bias on 64 nodes per octave (the centre of gravity's bias
// swings between near 0 and its envelope as the run above its threshold gains a pixel, within a
// few per cent of the width), the noise on 16 (smooth in the width).
struct Segment {
  int h = 0;
  double lw0 = 0, lw1 = 0;    // ln w at the ends
  std::vector<double> bias2;  // the mean square bias over the phase (px^2)
  std::vector<double> noise2; // the phase mean of sum_i (dx/dI_i)^2 (px^2 per (A / snr)^2)
  std::vector<double> shot2;  // the phase mean of sum_i (dx/dI_i)^2 I_i (the same units)
  double bias_per_lw = 0, noise_per_lw = 0;  // nodes per unit of ln w
};
struct FirstOrderTable {
  std::vector<Segment> seg;
};
constexpr double kTableMaxWidthPx = 28;  // beyond: the last node's bias, the noise by its power law

struct NodeSetup {
  double s;
  PeakOptions po;
  int R;
};
NodeSetup node_setup(double w, int h) {
  NodeSetup n{w / 4, {}, 0};
  n.po.zero_smooth_half_width = h;
  n.R = static_cast<int>(std::ceil(3.5 * n.s)) + h + 3;  // beyond 3.5 s: < e^-6 of the peak
  return n;
}

// The phase average of the squared bias (NaN: no phase with a peak).
double bias2_node(PeakDetector d, double w, int h) {
  const NodeSetup ns = node_setup(w, h);
  std::vector<double> I;
  double b2 = 0;
  int valid = 0;
  for (int p = 0; p < kPhases; ++p) {
    const double phase = (p + 0.5) / kPhases - 0.5;
    line_pixels(ns.s, phase, ns.R, I);
    const double x0 = detect(d, I, ns.R, ns.po);
    if (std::isnan(x0)) continue;
    ++valid;
    b2 += (x0 - phase) * (x0 - phase);
  }
  return valid ? b2 / valid : kNaN;
}

// The phase averages of the first-order noise variance per unit pixel variance (white) and per
// unit of shot variance I_i (the pixel's signal in units of A).
struct Noise2 {
  double white, shot;
};
Noise2 noise2_node(PeakDetector d, double w, int h) {
  const NodeSetup ns = node_setup(w, h);
  const int R = ns.R;
  // The pixels a detector uses, about the line's centre: the centre of gravity the run above half
  // the maximum (|k| < 1.18 s + 1/2), the fit the maximum and its neighbours, the zero crossing the
  // differences next to the maximum through its box filter; one pixel to spare.
  const int reach = d == PeakDetector::centre_of_gravity ? static_cast<int>(std::ceil(1.25 * ns.s)) + 2
                    : d == PeakDetector::gaussian_fit    ? 2
                                                         : h + 3;
  std::vector<double> I, J;
  double n2 = 0, s2 = 0;
  int valid = 0;
  for (int p = 0; p < kPhases; ++p) {
    const double phase = (p + 0.5) / kPhases - 0.5;
    line_pixels(ns.s, phase, R, I);
    if (std::isnan(detect(d, I, R, ns.po))) continue;
    ++valid;
    // dx/dI_i by central differences of the detector itself; for the 3-point fit, which works on
    // the pixels' logarithms, the step relative to a small pixel (a pixel at 0 has no logarithm).
    double var = 0, shot = 0;
    J = I;
    for (int k = -reach; k <= reach; ++k) {
      const auto i = static_cast<std::size_t>(k + R);
      const double step = d == PeakDetector::gaussian_fit ? 1e-6 * std::min(1.0, I[i]) : 1e-7;
      if (!(step > 0)) continue;
      J[i] = I[i] + step;
      const double xp = detect(d, J, R, ns.po);
      J[i] = I[i] - step;
      const double xm = detect(d, J, R, ns.po);
      J[i] = I[i];
      if (std::isnan(xp) || std::isnan(xm)) continue;
      const double g = (xp - xm) / (2 * step);
      var += g * g;
      shot += g * g * I[i];
    }
    n2 += var;
    s2 += shot;
  }
  return valid ? Noise2{n2 / valid, s2 / valid} : Noise2{kNaN, kNaN};
}

FirstOrderTable build_first_order(PeakDetector d) {
  FirstOrderTable t;
  for (int h = 0;; ++h) {
    const double w0 = std::max(kMinLineWidthPx, 8.0 * h - 4), w1 = std::min(kTableMaxWidthPx, 8.0 * h + 4);
    if (w0 >= kTableMaxWidthPx) break;
    Segment sg;
    sg.h = h;
    sg.lw0 = std::log(w0);
    sg.lw1 = std::log(w1);
    auto nodes = [&](int per_octave) { return std::max(2, static_cast<int>(std::ceil(per_octave * std::log2(w1 / w0))) + 1); };
    auto width = [&](int i, int n) { return std::exp(sg.lw0 + (sg.lw1 - sg.lw0) * i / (n - 1)); };
    // a node without a detection at any phase (NaN; not met on the tables' widths) takes the
    // value of its nearest neighbour that has one
    auto fill_nan = [](std::vector<double>& v) {
      const int n = static_cast<int>(v.size());
      for (int i = n - 2; i >= 0; --i)
        if (std::isnan(v[static_cast<std::size_t>(i)])) v[static_cast<std::size_t>(i)] = v[static_cast<std::size_t>(i + 1)];
      for (int i = 1; i < n; ++i)
        if (std::isnan(v[static_cast<std::size_t>(i)])) v[static_cast<std::size_t>(i)] = v[static_cast<std::size_t>(i - 1)];
    };
    const int nb = nodes(64), nn = nodes(16);
    sg.bias2.resize(static_cast<std::size_t>(nb));
    for (int i = 0; i < nb; ++i) sg.bias2[static_cast<std::size_t>(i)] = bias2_node(d, width(i, nb), h);
    sg.noise2.resize(static_cast<std::size_t>(nn));
    sg.shot2.resize(static_cast<std::size_t>(nn));
    for (int i = 0; i < nn; ++i) {
      const Noise2 n2 = noise2_node(d, width(i, nn), h);
      sg.noise2[static_cast<std::size_t>(i)] = n2.white;
      sg.shot2[static_cast<std::size_t>(i)] = n2.shot;
    }
    fill_nan(sg.bias2);
    fill_nan(sg.noise2);
    fill_nan(sg.shot2);
    sg.bias_per_lw = (nb - 1) / (sg.lw1 - sg.lw0);
    sg.noise_per_lw = (nn - 1) / (sg.lw1 - sg.lw0);
    t.seg.push_back(std::move(sg));
  }
  return t;
}

// Linear over the nodes of v at the node position u (clamped to the nodes).
double lerp_nodes(const std::vector<double>& v, double u) {
  const std::size_t n = v.size();
  u = std::clamp(u, 0.0, static_cast<double>(n - 1));
  const std::size_t i = std::min(n - 2, static_cast<std::size_t>(u));
  const double f = u - static_cast<double>(i);
  return v[i] + f * (v[i + 1] - v[i]);
}

const FirstOrderTable& first_order(PeakDetector d) {
  switch (d) {
    case PeakDetector::centre_of_gravity: {
      static const FirstOrderTable t = build_first_order(d);
      return t;
    }
    case PeakDetector::gaussian_fit: {
      static const FirstOrderTable t = build_first_order(d);
      return t;
    }
    case PeakDetector::zero_crossing: break;
  }
  static const FirstOrderTable t = build_first_order(PeakDetector::zero_crossing);
  return t;
}

// The squared bias and the noise coefficient squared at w (>= kMinLineWidthPx), linear in ln w
// between the nodes of w's own segment.
struct FirstOrder {
  double bias2, noise2, shot2;
  // the noise's variance per snr^-2 at the shot fraction f
  double noise2_at(double f) const { return f == 0 ? noise2 : (1 - f) * noise2 + f * shot2; }
};
FirstOrder first_order_at(PeakDetector d, double w, double lw) {  // lw = ln w
  const FirstOrderTable& t = first_order(d);
  if (w >= kTableMaxWidthPx) {
    const Segment& sg = t.seg.back();
    const std::size_t n = sg.noise2.size();
    const double dl = (sg.lw1 - sg.lw0) / static_cast<double>(n - 1);
    const double slope = std::log(sg.noise2[n - 1] / sg.noise2[n - 2]) / dl;  // d ln(noise^2) / d ln w
    const double slope_shot = std::log(sg.shot2[n - 1] / sg.shot2[n - 2]) / dl;
    return {sg.bias2.back(), sg.noise2[n - 1] * std::exp(slope * (lw - sg.lw1)),
            sg.shot2[n - 1] * std::exp(slope_shot * (lw - sg.lw1))};
  }
  const int h = static_cast<int>(std::lround(w / 8));  // peak_options_for_line(w / 4)
  const Segment& sg = t.seg[static_cast<std::size_t>(std::min<int>(h, static_cast<int>(t.seg.size()) - 1))];
  const double x = lw - sg.lw0;
  return {lerp_nodes(sg.bias2, x * sg.bias_per_lw), lerp_nodes(sg.noise2, x * sg.noise_per_lw),
          lerp_nodes(sg.shot2, x * sg.noise_per_lw)};
}
FirstOrder first_order_at(PeakDetector d, double w) { return first_order_at(d, w, std::log(w)); }

// ---- The Monte Carlo tables: where the first order does not hold ----------------------------------
// At a low snr the detectors are not linear in the noise: the centre of gravity's threshold follows
// the brightest of several noisy pixels, the 3-point fit divides by a noisy curvature, and on a line
// narrower than about 3 px the fit takes logarithms of neighbours near 0. There the model is run as
// the image would be: kPhases phases x kMcDraws noise draws per node, the same draws at every node
// (common random numbers: the tables are smooth in w and snr), the column clipped at 0 as the
// sensor clips electrons, the RMS of (detected - phase) over the columns with a peak (as the
// rendered image's statistics count them). Widths w_j = 0.25 * 2^(j/4) px, snr_k = 10^(1 + k/4).
constexpr int kMcDraws = 32, kMcStride = 48;  // noise draws per phase; pixels per column's draws
// The 3-point fit below kGaussFitTableMaxWidthPx: j = 0..14 (2 sqrt 2 px), k = 0..12 (10^4), its
// RMS error itself.
constexpr int kGaussWidths = 15, kGaussSnrs = 13;
// Every detector at snr 10 .. 100 (k = 0..4), j = 0..24 (16 px): the ratio of the Monte Carlo's
// RMS to the first order's sqrt(bias^2 + noise^2), which multiplies the first order there (1 at
// snr >= 100, where the two agree within 3 %).
constexpr int kRatioWidths = 25, kRatioSnrs = 5;

// splitmix64 (Steele, Lea & Flood, "Fast splittable pseudorandom number generators", OOPSLA 2014):
// a fixed stream, so the tables are the same on every platform (std::normal_distribution is not).
std::uint64_t splitmix64(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

// kPhases x kMcDraws columns of kMcStride standard normals (Box & Muller, Ann. Math. Stat. 29, 1958).
const std::vector<double>& mc_normals() {
  static const std::vector<double> z = [] {
    std::vector<double> v(static_cast<std::size_t>(kPhases * kMcDraws * kMcStride));
    std::uint64_t state = 0x6C74732D70656B21ULL;
    for (std::size_t i = 0; i + 1 < v.size(); i += 2) {
      const double u1 = (static_cast<double>(splitmix64(state) >> 11) + 0.5) * 0x1.0p-53;
      const double u2 = static_cast<double>(splitmix64(state) >> 11) * 0x1.0p-53;
      const double r = std::sqrt(-2 * std::log(u1));
      v[i] = r * std::cos(2 * std::numbers::pi * u2);
      v[i + 1] = r * std::sin(2 * std::numbers::pi * u2);
    }
    return v;
  }();
  return z;
}

// The Monte Carlo RMS error at width w for each snr_k, k = 0..n-1.
std::vector<double> mc_rms(PeakDetector d, double w, int n_snr) {
  const double s = w / 4;
  const PeakOptions po = peak_options_for_line(s);
  const int R = std::min((kMcStride - 1) / 2, static_cast<int>(std::ceil(3.5 * s)) + po.zero_smooth_half_width + 3);
  const std::size_t len = static_cast<std::size_t>(2 * R + 1);
  const std::vector<double>& z = mc_normals();
  std::vector<double> se(static_cast<std::size_t>(n_snr), 0.0), I, J(len);
  std::vector<int> n(static_cast<std::size_t>(n_snr), 0);
  for (int p = 0; p < kPhases; ++p) {
    const double phase = (p + 0.5) / kPhases - 0.5;
    line_pixels(s, phase, R, I);
    for (int k = 0; k < n_snr; ++k) {
      const double sigma = std::pow(10.0, -(1.0 + k / 4.0));
      for (int t = 0; t < kMcDraws; ++t) {
        const double* zc = &z[static_cast<std::size_t>(p * kMcDraws + t) * kMcStride];
        for (std::size_t i = 0; i < len; ++i) J[i] = std::max(0.0, I[i] + sigma * zc[i]);
        const double x = detect(d, J, R, po);
        if (std::isnan(x)) continue;
        se[static_cast<std::size_t>(k)] += (x - phase) * (x - phase);
        ++n[static_cast<std::size_t>(k)];
      }
    }
  }
  for (std::size_t k = 0; k < se.size(); ++k) se[k] = n[k] > 0 ? std::sqrt(se[k] / n[k]) : 1.0 / std::sqrt(12.0);
  return se;
}

using GaussTable = std::array<std::array<double, kGaussSnrs>, kGaussWidths>;
using RatioTable = std::array<std::array<double, kRatioSnrs>, kRatioWidths>;

GaussTable build_gauss_table() {
  GaussTable t{};
  for (int j = 0; j < kGaussWidths; ++j) {
    const std::vector<double> r = mc_rms(PeakDetector::gaussian_fit, 0.25 * std::exp2(j / 4.0), kGaussSnrs);
    std::copy(r.begin(), r.end(), t[static_cast<std::size_t>(j)].begin());
  }
  return t;
}

RatioTable build_ratio_table(PeakDetector d) {
  RatioTable t{};
  for (int j = 0; j < kRatioWidths; ++j) {
    const double w = 0.25 * std::exp2(j / 4.0);
    const std::vector<double> r = mc_rms(d, w, kRatioSnrs);
    const FirstOrder f = first_order_at(d, w);
    for (int k = 0; k < kRatioSnrs; ++k) {
      const double snr = std::pow(10.0, 1.0 + k / 4.0);
      const double fo = std::sqrt(f.bias2 + f.noise2 / (snr * snr));
      t[static_cast<std::size_t>(j)][static_cast<std::size_t>(k)] = std::isfinite(fo) && fo > 0 ? r[static_cast<std::size_t>(k)] / fo : 1.0;
    }
  }
  return t;
}

// Bilinear in (4 log2(w / 0.25), 4 (log10 snr - 1)) over a table, clamped to its nodes; from
// lw = ln w and ls = ln snr.
template <std::size_t NW, std::size_t NS>
double bilinear(const std::array<std::array<double, NS>, NW>& t, double lw, double ls) {
  constexpr double kPerLnW = 4 / std::numbers::ln2, kPerLnSnr = 4 / std::numbers::ln10;
  const double x = std::clamp(kPerLnW * (lw - std::log(0.25)), 0.0, NW - 1.0);
  const double y = std::clamp(kPerLnSnr * ls - 4, 0.0, NS - 1.0);
  const std::size_t i = std::min(NW - 2, static_cast<std::size_t>(x)), k = std::min(NS - 2, static_cast<std::size_t>(y));
  const double fx = x - static_cast<double>(i), fy = y - static_cast<double>(k);
  return (1 - fx) * ((1 - fy) * t[i][k] + fy * t[i][k + 1]) + fx * ((1 - fy) * t[i + 1][k] + fy * t[i + 1][k + 1]);
}

const RatioTable& ratio_table(PeakDetector d) {
  switch (d) {
    case PeakDetector::centre_of_gravity: {
      static const RatioTable t = build_ratio_table(d);
      return t;
    }
    case PeakDetector::gaussian_fit: {
      static const RatioTable t = build_ratio_table(d);
      return t;
    }
    case PeakDetector::zero_crossing: break;
  }
  static const RatioTable t = build_ratio_table(PeakDetector::zero_crossing);
  return t;
}

// ln snr, remembered per thread for the last snr asked (a scan asks one camera's snr at every
// point).
double ln_snr(double snr) {
  thread_local double last = 1, last_ln = 0;
  if (snr != last) last = snr, last_ln = std::log(snr);
  return last_ln;
}

// ---- The Monte Carlo under shot and read noise, per noise ------------------------------------------
// Signal-dependent noise adds a dimension (the shot fraction) in which the narrow-line fit is not
// smooth enough to interpolate (its error comes from noise on neighbours whose signal is a few
// electrons against the read noise), so its Monte Carlo is run at the noise asked, over the width
// alone, on the same width nodes, phases and draw counts as the white tables. The draws: per pixel
// the renderer's noise (sim::render_column, DESIGN.md "Stripe image and peak detectors"): Poisson
// electrons of mean mu = A_e I_i, A_e = snr^2 / f the brightest pixel's electrons, by inversion of
// a uniform below mu = 32, else round(mu + sqrt(mu) z'), with z' the uniform's normal quantile (one
// draw, so the two branches meet), plus read noise r z (r / A_e = sqrt(1 - f) / snr), z the white
// tables' normals; the column (S + r z) / A_e clipped at 0.
struct ShotDraws {
  std::vector<double> u, z;  // kPhases x kMcDraws x kMcStride: uniforms and their normal quantiles
};
const ShotDraws& shot_draws() {
  static const ShotDraws d = [] {
    ShotDraws s;
    const std::size_t n = static_cast<std::size_t>(kPhases * kMcDraws * kMcStride);
    s.u.resize(n);
    s.z.resize(n);
    std::uint64_t state = 0x73686F742D6E6F69ULL;  // a stream of its own
    for (std::size_t i = 0; i + 1 < n; i += 2) {
      // Box-Muller again (independent of the read noise's normals), and u = Phi(z) for each
      const double u1 = (static_cast<double>(splitmix64(state) >> 11) + 0.5) * 0x1.0p-53;
      const double u2 = static_cast<double>(splitmix64(state) >> 11) * 0x1.0p-53;
      const double r = std::sqrt(-2 * std::log(u1));
      s.z[i] = r * std::cos(2 * std::numbers::pi * u2);
      s.z[i + 1] = r * std::sin(2 * std::numbers::pi * u2);
      s.u[i] = 0.5 * std::erfc(-s.z[i] / std::numbers::sqrt2);
      s.u[i + 1] = 0.5 * std::erfc(-s.z[i + 1] / std::numbers::sqrt2);
    }
    return s;
  }();
  return d;
}

// The Monte Carlo RMS error at width w under PeakNoise{snr, f}, f > 0.
double mc_rms_shot(PeakDetector d, double w, double snr, double f) {
  const double s = w / 4;
  const PeakOptions po = peak_options_for_line(s);
  const int R = std::min((kMcStride - 1) / 2, static_cast<int>(std::ceil(3.5 * s)) + po.zero_smooth_half_width + 3);
  const std::size_t len = static_cast<std::size_t>(2 * R + 1);
  const std::vector<double>& z = mc_normals();
  const ShotDraws& sd = shot_draws();
  const double a_e = snr * snr / f, read = std::sqrt(1 - f) / snr * a_e;  // electrons
  constexpr double kInversionMax = 32;
  // Per phase and pixel the mean, and below kInversionMax the Poisson pmf and cdf at the mode
  // k0 = floor(mu), so that each draw's inversion walks from the mode (about sqrt(mu) steps, not
  // mu), multiplying by mu / k or k / mu from tables of 1 / k and of 1 / mu (no division).
  constexpr int kMaxK = 256;  // a pixel's electrons, at most (mu < 32: P(k > 256) < 1e-150)
  static const std::array<double, kMaxK + 1> inv_k = [] {
    std::array<double, kMaxK + 1> t{};
    for (int k = 1; k <= kMaxK; ++k) t[static_cast<std::size_t>(k)] = 1.0 / k;
    return t;
  }();
  std::vector<double> I, J(len), mu(len), inv_mu(len), sq_mu(len), p0(len), F0(len);
  std::vector<int> k0(len);
  double se = 0;
  int n = 0;
  for (int p = 0; p < kPhases; ++p) {
    const double phase = (p + 0.5) / kPhases - 0.5;
    line_pixels(s, phase, R, I);
    for (std::size_t i = 0; i < len; ++i) {
      mu[i] = a_e * I[i];
      sq_mu[i] = std::sqrt(mu[i]);
      if (mu[i] < kInversionMax) {
        double pk = std::exp(-mu[i]), F = pk;
        const int m = static_cast<int>(mu[i]);
        for (int k = 1; k <= m; ++k) pk *= mu[i] * inv_k[static_cast<std::size_t>(k)], F += pk;
        k0[i] = m, p0[i] = pk, F0[i] = F;
        inv_mu[i] = mu[i] > 0 ? 1 / mu[i] : 0.0;
      }
    }
    for (int t = 0; t < kMcDraws; ++t) {
      const std::size_t o = static_cast<std::size_t>(p * kMcDraws + t) * kMcStride;
      for (std::size_t i = 0; i < len; ++i) {
        double e;
        if (mu[i] < kInversionMax) {  // the Poisson quantile of u: the least k with F(k) >= u
          const double u = sd.u[o + i];
          int k = k0[i];
          double pk = p0[i], F = F0[i];
          if (F < u) {
            while (F < u && k < kMaxK) ++k, pk *= mu[i] * inv_k[static_cast<std::size_t>(k)], F += pk;
          } else {
            while (k > 0 && F - pk >= u) F -= pk, pk *= k * inv_mu[i], --k;
          }
          e = k;
        } else {
          e = std::round(mu[i] + sq_mu[i] * sd.z[o + i]);
        }
        J[i] = std::max(0.0, (e + read * z[o + i]) / a_e);
      }
      const double x = detect(d, J, R, po);
      if (std::isnan(x)) continue;
      se += (x - phase) * (x - phase);
      ++n;
    }
  }
  return n > 0 ? std::sqrt(se / n) : 1.0 / std::sqrt(12.0);
}

// The Monte Carlo tables of one noise with f > 0: the 3-point fit's RMS on the gauss table's widths
// (w_j = 0.25 * 2^(j/4), j < kGaussWidths), every detector's ratio to the first order on the ratio
// table's (below snr 100; where not used, 1). The fit's ratio is used only from kGaussFitTableMaxWidthPx
// (node j = 14) up, so its nodes below are not run.
struct ShotTables {
  std::array<double, kGaussWidths> gauss{};
  std::array<double, kRatioWidths> ratio{};
};
ShotTables build_shot_tables(PeakDetector d, double snr, double f) {
  ShotTables t;
  t.gauss.fill(1.0 / std::sqrt(12.0));
  t.ratio.fill(1.0);
  if (d == PeakDetector::gaussian_fit)
    for (int j = 0; j < kGaussWidths; ++j) t.gauss[static_cast<std::size_t>(j)] = mc_rms_shot(d, 0.25 * std::exp2(j / 4.0), snr, f);
  if (snr < 100)
    for (int j = d == PeakDetector::gaussian_fit ? kGaussWidths - 1 : 0; j < kRatioWidths; ++j) {
      const double w = 0.25 * std::exp2(j / 4.0);
      const FirstOrder fo1 = first_order_at(d, w);
      const double fo = std::sqrt(fo1.bias2 + fo1.noise2_at(f) / (snr * snr));
      t.ratio[static_cast<std::size_t>(j)] = std::isfinite(fo) && fo > 0 ? mc_rms_shot(d, w, snr, f) / fo : 1.0;
    }
  return t;
}

// Linear in 4 log2(w / 0.25) over a table's nodes, clamped to them; from lw = ln w.
template <std::size_t NW>
double linear_in_lw(const std::array<double, NW>& t, double lw) {
  constexpr double kPerLnW = 4 / std::numbers::ln2;
  const double x = std::clamp(kPerLnW * (lw - std::log(0.25)), 0.0, NW - 1.0);
  const std::size_t i = std::min(NW - 2, static_cast<std::size_t>(x));
  const double fx = x - static_cast<double>(i);
  return (1 - fx) * t[i] + fx * t[i + 1];
}

// The tables of (d, snr, f), built on the first call with that noise. A map under a mutex holds the
// last kShotCacheSize noises asked (the oldest dropped first; a table in use stays alive through its
// shared_ptr); each thread remembers the last one it read, so a run of calls at one noise takes no
// lock. The build runs outside the lock (two threads asking one new noise may both build it; the
// same numbers).
constexpr std::size_t kShotCacheSize = 64;
using ShotKey = std::tuple<int, double, double>;
const ShotTables* shot_tables(PeakDetector d, double snr, double f) {
  const ShotKey key{static_cast<int>(d), snr, f};
  thread_local ShotKey last_key{-1, 0.0, 0.0};
  thread_local std::shared_ptr<const ShotTables> last;
  if (last && key == last_key) return last.get();
  static std::mutex m;
  static std::map<ShotKey, std::pair<std::uint64_t, std::shared_ptr<const ShotTables>>> cache;
  static std::uint64_t clock = 0;
  {
    std::lock_guard<std::mutex> lock(m);
    if (auto it = cache.find(key); it != cache.end()) {
      it->second.first = ++clock;
      last_key = key;
      last = it->second.second;
      return last.get();
    }
  }
  auto built = std::make_shared<const ShotTables>(build_shot_tables(d, snr, f));
  std::lock_guard<std::mutex> lock(m);
  if (cache.size() >= kShotCacheSize) {
    auto oldest = cache.begin();
    for (auto it = cache.begin(); it != cache.end(); ++it)
      if (it->second.first < oldest->second.first) oldest = it;
    cache.erase(oldest);
  }
  auto& slot = cache[key];
  if (!slot.second) slot.second = built;
  slot.first = ++clock;
  last_key = key;
  last = slot.second;
  return last.get();
}

void check_noise(const PeakNoise& n) {
  if (!std::isfinite(n.snr) || n.snr <= 0) throw std::invalid_argument("snr must be a finite positive number");
  if (!(n.shot_fraction >= 0 && n.shot_fraction <= 1))
    throw std::invalid_argument("shot_fraction must be within [0, 1]");
}

}  // namespace

PeakNoise peak_noise_from_electrons(double peak_e, double read_noise_e) {
  if (!std::isfinite(peak_e) || peak_e <= 0) throw std::invalid_argument("peak_e must be a finite positive number");
  if (!std::isfinite(read_noise_e) || read_noise_e < 0) throw std::invalid_argument("read_noise_e must be a finite number >= 0");
  const double var = peak_e + read_noise_e * read_noise_e;
  return {peak_e / std::sqrt(var), peak_e / var};
}

double peak_bias_px(PeakDetector d, double line_width_px, double phase_px) {
  if (!std::isfinite(line_width_px) || line_width_px <= 0)
    throw std::invalid_argument("line_width_px must be a finite positive number");
  if (!(std::abs(phase_px) <= 0.5)) throw std::invalid_argument("phase_px must be within [-1/2, 1/2]");
  const double s = line_width_px / 4;
  const PeakOptions po = peak_options_for_line(s);
  const int R = static_cast<int>(std::ceil(4 * s)) + po.zero_smooth_half_width + 4;
  std::vector<double> I;
  line_pixels(s, phase_px, R, I);
  return detect(d, I, R, po) - phase_px;
}

double peak_bias_rms_px(PeakDetector d, double line_width_px) {
  return std::sqrt(first_order_at(d, checked_width(line_width_px)).bias2);
}

double peak_noise_sigma_px(PeakDetector d, double line_width_px, double snr) {
  const double w = checked_width(line_width_px);
  if (!std::isfinite(snr) || snr <= 0) throw std::invalid_argument("snr must be a finite positive number");
  return std::sqrt(first_order_at(d, w).noise2) / snr;
}

double peak_noise_sigma_px(PeakDetector d, double line_width_px, PeakNoise noise) {
  const double w = checked_width(line_width_px);
  check_noise(noise);
  return std::sqrt(first_order_at(d, w).noise2_at(noise.shot_fraction)) / noise.snr;
}

double peak_sigma_v_px(PeakDetector d, double line_width_px, double snr) {
  const double w = checked_width(line_width_px);
  if (!std::isfinite(snr) || snr <= 0) throw std::invalid_argument("snr must be a finite positive number");
  const double lw = std::log(w);
  if (d == PeakDetector::gaussian_fit && w < kGaussFitTableMaxWidthPx) {
    static const GaussTable t = build_gauss_table();
    return bilinear(t, lw, ln_snr(snr));
  }
  const FirstOrder f = first_order_at(d, w, lw);
  const double fo = std::sqrt(f.bias2 + f.noise2 / (snr * snr));
  return snr < 100 ? fo * bilinear(ratio_table(d), lw, ln_snr(snr)) : fo;
}

double peak_sigma_v_px(PeakDetector d, double line_width_px, PeakNoise noise) {
  if (noise.shot_fraction == 0) return peak_sigma_v_px(d, line_width_px, noise.snr);  // white: the tables above
  const double w = checked_width(line_width_px);
  check_noise(noise);
  const double snr = noise.snr, f = noise.shot_fraction;
  const ShotTables* t = shot_tables(d, snr, f);  // alive while this thread's last noise is this one
  const double lw = std::log(w);
  if (d == PeakDetector::gaussian_fit && w < kGaussFitTableMaxWidthPx) return linear_in_lw(t->gauss, lw);
  const FirstOrder fo1 = first_order_at(d, w, lw);
  const double fo = std::sqrt(fo1.bias2 + fo1.noise2_at(f) / (snr * snr));
  return snr < 100 ? fo * linear_in_lw(t->ratio, lw) : fo;
}

PeakSigmaCurve::PeakSigmaCurve(PeakDetector d, double snr) : PeakSigmaCurve(d, PeakNoise{snr, 0}) {}

PeakSigmaCurve::PeakSigmaCurve(PeakDetector d, PeakNoise noise) : detector_(d), noise_(noise) {
  check_noise(noise);
  static_assert(kU0 == 0.0625f && kU1 == 256.0f, "the nodes span whole octaves of u: kU0 and kU1 powers of 2");
  const std::uint32_t last = (std::bit_cast<std::uint32_t>(kU1) >> kShift) - kBase;  // kU1's node
  sigma_v_px_.resize(last + 1);
  for (std::uint32_t k = 0; k <= last; ++k)
    sigma_v_px_[k] = peak_sigma_v_px(d, std::sqrt(static_cast<double>(std::bit_cast<float>((kBase + k) << kShift))), noise);
}

double PeakSigmaCurve::outside(double line_width_px) const {
  return peak_sigma_v_px(detector_, line_width_px, noise_);  // w <= 0 or NaN: throws naming it
}

double PeakSigmaCurve::wide(double u_px2) const { return peak_sigma_v_px(detector_, std::sqrt(u_px2), noise_); }

}  // namespace lts::calc
