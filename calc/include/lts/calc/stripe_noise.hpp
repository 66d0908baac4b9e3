#pragma once
// The laser stripe's height noise from physics (DESIGN.md "Noise model", "Stripe noise from
// physics"): speckle (Dorsch, Haeusler and Herrmann, Appl. Opt. 33(7), 1994), the sub-pixel peak
// detector's noise from the line's width on the sensor and the signal-to-noise ratio, a simple
// light budget for that ratio, and which of pixel, peak detection or speckle binds. Pure math,
// no I/O. Lengths in mm, angles in radians (*_rad), widths on the sensor in pixels (*_px).
#include <bit>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <optional>
#include <string_view>
#include <utility>
#include <vector>

#include "lts/calc/peak_detect.hpp"

namespace lts::calc {

// ---- Speckle ------------------------------------------------------------------------------------
// The observation aperture's half-angle seen from the point, small-angle form: the entrance
// pupil's diameter f/N over twice the distance from the pupil to the point,
// sin u_obs ~ (f / N) / (2 d). Throws std::invalid_argument
// naming the input when f, N or d is not a finite positive number or the result exceeds 1.
double speckle_sin_u_obs(double f_mm, double f_number, double distance_mm);

// Dorsch et al. 1994 (and Haeusler and Willomitzer 2022): the height uncertainty of a coherent
// line on an optically rough surface, along the illumination direction,
//   sigma_z = C lambda / (2 pi sin u_obs sin theta),
// C the speckle contrast (1: fully developed speckle), theta the angle between illumination and
// observation (at the working point, the tilt beta). The lateral part, C lambda / (2 pi sin
// u_obs), is the centroid's uncertainty perpendicular to the observation; / sin theta maps it on
// the illumination ray. Throws std::invalid_argument naming the input (lambda, sin u_obs, theta
// in (0, pi), C >= 0).
double speckle_sigma_z_mm(double wavelength_nm, double sin_u_obs, double theta_rad, double contrast = 1.0);
// Its lateral part alone (perpendicular to the observation ray, in the object), mm.
double speckle_sigma_lateral_mm(double wavelength_nm, double sin_u_obs, double contrast = 1.0);

// ---- The line's width on the sensor --------------------------------------------------------------
// The laser's line width (1/e^2 full width, lasers.toml) at a distance from the laser: the
// datasheet's table (distance ascending) interpolated linearly, held constant beyond its ends;
// without a table the focused width w0. Throws std::invalid_argument for a table that does not
// ascend or holds a non-positive width.
double line_width_at_mm(double w0_mm, const std::vector<std::pair<double, double>>& width_vs_distance_mm,
                        double distance_mm);

// The width across the stripe seen perpendicular to the observation ray (mm, in the object): the
// laser sheet of thickness w cuts a plane part in a strip w / cos(i) wide, i the incidence (the
// angle between the part's normal and the laser ray, within the plane of laser ray and
// observation ray, positive when the normal leans away from the camera); the observation makes
// the angle theta with the laser ray, so the strip's component perpendicular to it is
//   w |cos(theta + i)| / cos(i)
// (i = 0: a horizontal plate seen at the tilt theta, w cos(theta); theta + i = 90 deg: seen edge
// on). Throws std::invalid_argument for |i| >= 90 deg. Derivation: DESIGN.md "Stripe noise from
// physics".
double line_width_seen_mm(double width_mm, double theta_rad, double incidence_rad = 0.0);

// The lens' blur of the line on the sensor (DESIGN.md "Stripe noise from physics"). Diffraction:
// the Airy pattern's core as a Gaussian of sigma = 0.21 lambda / NA (Zhang, Zerubia and
// Olivo-Marin, Appl. Opt. 46(10), 2007, the paraxial widefield PSF), NA = 1 / (2 N) on the image
// side, so sigma = kAiryGaussSigmaPerLambdaN lambda N on the sensor (a least-squares Gaussian fit
// to the line-spread function, the Airy pattern integrated along the line, gives 0.418 lambda N,
// tests/calc/test_stripe_noise.cpp). N here is the image-side working F-number N_w = N (1 + m) of
// the lens focused at magnification m (optics.hpp working_f_number): the lens' F-number itself
// only for a lens focused at infinity. Every caller passes N_w.
inline constexpr double kAiryGaussSigmaPerLambdaN = 0.42;
// Its sigma in pixels, kAiryGaussSigmaPerLambdaN (wavelength_nm 1e-3) N_w / pixel_um, and its
// 1/e^2 full width, 4 sigma. Throw std::invalid_argument naming the input for a wavelength, F-number
// or pixel that is not a finite positive number.
double diffraction_sigma_px(double wavelength_nm, double working_f_number, double pixel_um);
double diffraction_width_px(double wavelength_nm, double working_f_number, double pixel_um);
// The line's 1/e^2 full width on the sensor: the geometric width (the sheet cut by the surface
// and projected, px, >= 0), the diffraction blur's (1/e^2 full width, px, >= 0) and the defocus
// blur circle's diameter c (px, >= 0; its Gaussian equivalent has sigma c / 4, the uniform disc's
// rms radius c / (2 sqrt 2) being sigma sqrt 2, so its 1/e^2 width is c) in quadrature, the
// convolution of Gaussians (their variances add): sqrt(g g + (b b + c c)) in that order (the
// simulator's per-point code computes it so, bit for bit), at least kMinLineWidthPx.
double line_width_on_sensor_px(double geometric_px, double diffraction_px, double defocus_px = 0.0);

// ---- The peak detector ---------------------------------------------------------------------------
// The narrowest line the detector model covers (1/e^2 full width, px): a narrower line seen is
// taken as this wide. At 0.25 px (sigma 1/16 px) nearly all of the line falls in one pixel, and the
// detectors' errors are within a few per cent of a line of zero width (the quantisation limit,
// 1/sqrt(12) px for the centre of gravity).
inline constexpr double kMinLineWidthPx = 0.25;

// PeakDetector, its names and parse_peak_detector: peak_detect.hpp.

// The model of the detectors' error (DESIGN.md "Stripe noise from physics" derives it): a Gaussian
// line of 1/e^2 full width w_px (sigma s = w / 4) integrated over unit pixels of fill factor 1 (as
// sim::render_column), its centre at a sub-pixel phase phi from a pixel's centre; independent
// noise at every pixel of variance (electrons) S_i + r^2, shot noise (Poisson) of the pixel's
// signal S_i and read noise r (EMVA 1288 release 4.0, the linear camera model), the brightest
// pixel's signal with the line centred on it A = erf(1 / (2 sqrt(2) s)) times the line's integral;
// the detectors of peak_detect.hpp with lts-sim's options (peak_options_for_line(s)).
//
// The noise, in units of A: with snr = A / sqrt(A + r^2) (that pixel's) and the shot fraction
// f = A / (A + r^2) (the shot noise's share of its variance), pixel i of signal I_i (I = S / A)
// has variance (f I_i + 1 - f) / snr^2. f = 0 is white noise of A / snr at every pixel (what is
// known when only an snr is given: the functions taking an snr alone); f = 1 pure shot noise.
struct PeakNoise {
  double snr = 0;            // the centred line's brightest pixel: A / its noise's sigma, > 0
  double shot_fraction = 0;  // f = A / (A + r^2) in [0, 1]; 0: white noise
};
// From the brightest pixel's signal A (peak_e, > 0) and the read noise r (>= 0), electrons:
// snr = A / sqrt(A + r^2), f = A / (A + r^2). Throws std::invalid_argument naming the input.
PeakNoise peak_noise_from_electrons(double peak_e, double read_noise_e);

// The detector's error without noise at the phase phi (px, in [-1/2, 1/2]): the detector run on
// the noise-free pixel integrals, less phi (pixel locking, the S-curve; Fisher & Naidu 1996). NaN
// where the detector finds no peak (the 3-point fit on a line so narrow that its neighbours
// underflow). Throws std::invalid_argument for w <= 0 or |phi| > 1/2.
double peak_bias_px(PeakDetector d, double line_width_px, double phase_px);

// Its RMS over a uniform phase (px): a table over the width built once (the midpoint rule over
// 64 phases), interpolated. The width is taken as at least kMinLineWidthPx.
double peak_bias_rms_px(PeakDetector d, double line_width_px);

// The noise part alone to first order in the noise (px): sqrt of the phase average of
// sum_i (dx/dI_i)^2 (A / snr)^2, the derivatives of the detector itself (central differences), a
// table over the width built with the bias'. Valid while the noise is small against the pixels the
// detector uses (not the 3-point fit on lines narrower than about 3 px at low snr).
double peak_noise_sigma_px(PeakDetector d, double line_width_px, double snr);
// The same under signal-dependent noise: sqrt of the phase average of sum_i (dx/dI_i)^2 (f I_i +
// 1 - f) / snr^2 (a second table, sum_i (dx/dI_i)^2 I_i, built with the first).
double peak_noise_sigma_px(PeakDetector d, double line_width_px, PeakNoise noise);

// The widest line the 3-point fit's Monte Carlo table covers (2 sqrt 2 px, sigma 0.71 px).
inline constexpr double kGaussFitTableMaxWidthPx = 2.0 * std::numbers::sqrt2;

// The standard deviation (px) of the detector's estimate for a point of unknown sub-pixel phase:
// its RMS error over a uniform phase and the noise,
//   sigma_v = sqrt(bias_rms^2 + noise^2)
// (the phase-average of the squared error: the bias and the zero-mean noise are uncorrelated to
// first order). For the 3-point Gaussian fit on a line narrower than kGaussFitTableMaxWidthPx the
// first order does not hold (the log of neighbours near zero); there sigma_v is the RMS error of
// the detected columns over a deterministic Monte Carlo of the model, a table over width and snr
// (10 .. 10^4, clamped outside) built once, as the rendered image's statistics (a column without a
// peak is not counted). Validated against the detectors on rendered columns within 20 % over
// w 0.5-10 px, snr 10-1000 (tests/sim/test_stripe_validation.cpp). Cost per call: a table lookup
// (the tables are built on a detector's first call, a few ms). Throws std::invalid_argument for
// w <= 0 or snr <= 0 (naming them).
double peak_sigma_v_px(PeakDetector d, double line_width_px, double snr);
// The same under the noise of PeakNoise: shot_fraction 0 is the function above (its tables, bit for
// bit); above 0 the first order reads the shot table as well, and the Monte Carlo parts (the 3-point
// fit below kGaussFitTableMaxWidthPx at every snr, every detector's ratio below snr 100) are run at
// this noise itself, drawing what the renderer draws: Poisson electrons of mean A I_i (by inversion
// below a mean of 32, else round(mean + sqrt(mean) z)) plus Gaussian read noise, clipped at 0. Those
// tables, over the width alone, are built on a noise's first call (a few ms; kept for the last 64
// noises asked, shared between threads) and read as the white ones. Validated against the
// detectors on rendered columns with shot and read noise (tests/sim/test_stripe_validation.cpp).
// Throws std::invalid_argument for w <= 0, snr <= 0 or a shot fraction outside [0, 1].
double peak_sigma_v_px(PeakDetector d, double line_width_px, PeakNoise noise);
// peak_sigma_v_px at one detector and noise (a camera's, in the scan's physics noise), as a function
// of the width alone, for millions of points: its values computed once at nodes from
// kMinLineWidthPx to kPeakCurveMaxWidthPx and linearly interpolated between them (a few ns a
// point against 25-38 ns a call); wider lines call peak_sigma_v_px. The nodes are uniform in the
// float bit pattern of the width's square u = w^2, kNodesPerOctave per octave of u, so the node
// and the fraction are bits of float(u): no square root (the scan has u = w_geom^2 + blur^2 and
// reads sigma_at_width_squared; a square root there cost about 2.5 % of the plain scan,
// docs/BENCHMARKS.md 2026-12-22). The steps are relative, dw / w <= 1 / (2 kNodesPerOctave):
// from 3e-5 px at the floor to 0.00098 px at 16 px (the table of 1/1024 px steps before
// 2026-12-22 at the top, finer below; 12 octaves, 49 153 nodes, 393 kB, about 1.6 ms to build,
// under shot noise 17.7 ms CPU the first time at snr 70, the noise's own Monte Carlo).
// Fine steps because the model is not smooth: the zero crossing's box filter steps with the
// width, and the centre of gravity's bias at high snr ripples as pixels cross its threshold.
// Measured against peak_sigma_v_px on widths off the nodes, three detectors at snr 10, 70 and
// 1000 and under the default light budget: 99.9 % of widths within 1.8e-4 relative, all within
// 7.9e-3 (the centre of gravity at snr 1000 near 11.74 px) (tests/calc/test_stripe_noise.cpp).
// Throws as peak_sigma_v_px for snr <= 0 and, when called, for w <= 0 (NaN too).
inline constexpr double kPeakCurveMaxWidthPx = 16.0;
class PeakSigmaCurve {
 public:
  static constexpr int kNodesPerOctaveLog2 = 12;
  static constexpr std::uint32_t kNodesPerOctave = 1u << kNodesPerOctaveLog2;
  PeakSigmaCurve(PeakDetector d, double snr);  // white noise: PeakNoise{snr, 0}
  PeakSigmaCurve(PeakDetector d, PeakNoise noise);
  double operator()(double line_width_px) const {
    if (!(line_width_px > 0)) return outside(line_width_px);
    return sigma_at_width_squared(line_width_px * line_width_px);
  }
  // The same at the width's square u = w^2 (px^2): u below kMinLineWidthPx^2 (and NaN) reads the
  // floor's value, u above kPeakCurveMaxWidthPx^2 the function at sqrt(u).
  double sigma_at_width_squared(double u_px2) const {
    const float u = static_cast<float>(u_px2);
    if (!(u >= kU0)) return sigma_v_px_[0];
    if (!(u < kU1)) return wide(u_px2);
    const auto bits = std::bit_cast<std::uint32_t>(u);
    const std::uint32_t k = (bits >> kShift) - kBase;
    const double t = static_cast<double>(bits & kFraction) * (1.0 / (1u << kShift));
    const double* s = sigma_v_px_.data() + k;
    return s[0] + t * (s[1] - s[0]);
  }

 private:
  static constexpr float kU0 = static_cast<float>(kMinLineWidthPx * kMinLineWidthPx);        // 2^-4
  static constexpr float kU1 = static_cast<float>(kPeakCurveMaxWidthPx * kPeakCurveMaxWidthPx);  // 2^8
  static constexpr int kShift = 23 - kNodesPerOctaveLog2;  // a float's mantissa bits below the node's
  static constexpr std::uint32_t kFraction = (1u << kShift) - 1;
  static constexpr std::uint32_t kBase = std::bit_cast<std::uint32_t>(kU0) >> kShift;
  double outside(double line_width_px) const;  // w <= 0 or NaN: peak_sigma_v_px throws
  double wide(double u_px2) const;             // peak_sigma_v_px at sqrt(u)
  PeakDetector detector_;
  PeakNoise noise_;
  std::vector<double> sigma_v_px_;  // at the widths sqrt(bit_cast<float>((kBase + k) << kShift))
};

// The Cramer-Rao bound of the same problem (an unbiased estimator's floor), for reference:
// sigma_v >= sqrt(2 s / sqrt(pi)) / snr (the sum over pixels taken as an integral, s >~ 0.5 px).
double peak_sigma_v_crb_px(double line_width_px, double snr);

// The triangulation model's height per image row (DESIGN.md "Calculator"): sigma_z = sigma_v
// ps_v / sin(beta). Throws std::invalid_argument for beta outside (0, pi/2].
double peak_sigma_z_mm(double sigma_v_px, double ps_v_mm, double beta_rad);

// ---- A simple light budget for the SNR (to be replaced by the optics' exposure model) -----------
// The exposure is set so the line's peak fills `fill` of the full well (what a vendor's auto
// exposure aims at); shot noise (Poisson) and read noise then give
//   snr = S / sqrt(S + r^2),  S = fill * full_well_e electrons, r = read_noise_e.
// The quantum efficiency does not enter while the laser can fill the well: it sets the exposure,
// not the electrons. Defaults where the catalogue has no figure: a 10 000 e- well and 10 e- read
// noise (typical of the global-shutter CMOS sensors in cameras.toml), fill 0.5.
struct WellFillBudget {
  double full_well_e = 10000;
  double read_noise_e = 10;
  double fill = 0.5;
};
double snr_from_light_budget(const WellFillBudget& b);
// The budget's noise for the peak detector: peak_noise_from_electrons(fill * full_well_e,
// read_noise_e) (its snr is snr_from_light_budget's). Throws as snr_from_light_budget.
PeakNoise peak_noise_from_light_budget(const WellFillBudget& b);

// ---- Which limit binds ---------------------------------------------------------------------------
// pixel: the height step of one pixel (or peak-mode step), ps_z; peak: the peak detector's
// sigma_z; speckle: the speckle sigma_z. The largest binds (ties to the first in this order).
enum class BindingLimit { pixel, peak, speckle };
std::string_view to_string(BindingLimit b);
BindingLimit binding_limit(double pixel_ps_z_mm, double peak_sigma_z_mm, double speckle_sigma_z_mm);

// ---- At the working point (lts-calc, lts-design) -------------------------------------------------
// A flat part under a vertical laser at the design's working point: theta = beta, the distance
// from the pupil d, the pixel footprint ps_v = COV_V / VRes (DESIGN.md "Calculator"). Speckle
// needs lambda and N; the peak needs the line width and the snr. What is missing is absent.
// The geometric widths working_point_noise searches for the best line: 1 to 12 px in steps of
// 1/8 px, each seen with the lens' blur (line_width_on_sensor_px).
inline constexpr double kBestLineWidthMinPx = 1.0, kBestLineWidthMaxPx = 12.0, kBestLineWidthStepPx = 0.125;
struct WorkingPointNoiseInputs {
  double f_mm = 0;
  double d_mm = 0;
  double beta_deg = 0;
  double ps_v_mm = 0;  // the pixel footprint across the line at d
  double ps_z_mm = 0;  // the design's height step (pixel or peak-mode step)
  std::optional<double> wavelength_nm;
  std::optional<double> f_number;
  double speckle_contrast = 1.0;
  std::optional<double> line_width_mm;  // 1/e^2 full width at the working point
  double snr = 0;                       // > 0 when line_width_mm is given
  double shot_fraction = 0;             // PeakNoise's: 0 white (an snr given), else the light budget's
  // The pitch (um) of the pixels ps_v is the footprint of (a colour sensor's channel pitch): with
  // f_number, the lens' diffraction blur of the line (diffraction_width_px at wavelength_nm, else
  // kDefaultLaserWavelengthNm of sensor.hpp, and at the working F-number N (1 + m), m the
  // magnification f / (focus - f) at the focus distance) widens the line seen; absent, no blur.
  std::optional<double> pixel_um;
  // The lens' focus distance (mm, > f_mm); absent: d_mm, the lens focused at the working point.
  std::optional<double> focus_mm;
  PeakDetector detector = PeakDetector::centre_of_gravity;
};
struct WorkingPointNoise {
  std::optional<double> sin_u_obs;
  std::optional<double> speckle_sigma_z_mm;
  std::optional<double> line_width_px;  // seen on the sensor: the geometric width and the blur's
  std::optional<double> geometric_line_width_px;  // the sheet cut by the part and projected alone
  std::optional<double> blur_width_px;  // the lens' diffraction blur (1/e^2 full width), with pixel_um
  std::optional<double> blur_working_f_number;  // N (1 + m), the F-number blur_width_px is computed at
  std::optional<double> peak_sigma_v_px;
  std::optional<double> peak_sigma_z_mm;
  // The line width on the sensor that would leave the detector its least sigma_v at this snr (the
  // pixel-locking bias falls with the width, the noise grows with it), searched over the geometric
  // widths kBestLineWidth*Px each seen with the blur, with that sigma_v and sigma_z, and the 1/e^2
  // width at the part whose geometric width that is (line_width_seen_mm inverted): what focusing
  // the laser wider would buy. best_line_width_px is the width seen (the blur's included). With
  // line_width_mm.
  std::optional<double> best_line_width_px;
  std::optional<double> best_line_width_mm;
  std::optional<double> best_peak_sigma_v_px;
  std::optional<double> best_peak_sigma_z_mm;
  double pixel_ps_z_mm = 0;
  BindingLimit binding = BindingLimit::pixel;  // among the figures present
  // the larger of the two sigmas present (0 when neither): what --sigma-z is checked against
  double sigma_z_mm = 0;
};
WorkingPointNoise working_point_noise(const WorkingPointNoiseInputs& in);

}  // namespace lts::calc
