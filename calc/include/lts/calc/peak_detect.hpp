#pragma once
// Sub-pixel peak detectors of a laser line across one image column (DESIGN.md "Stripe image and
// peak detectors"). Pure functions of a column of intensities (any linear unit: electrons or
// digital numbers; each detector is invariant to the scale). Positions are in pixels of the span:
// pixel i's centre is at i, so a caller adds the row of span[0].
//
// The three detectors compared by Fisher & Naidu, "A comparison of algorithms for subpixel peak
// detection", in Sanz (ed.), Image Technology, Springer 1996, pp. 385-404:
//  - threshold centre of gravity: the intensity-weighted mean of the run of pixels around the
//    maximum above the threshold, each weighted by its excess over the threshold;
//  - 3-point Gaussian fit: the vertex of the parabola through the logarithms of the maximum and
//    its two neighbours (exact for a sampled Gaussian);
//  - derivative zero-crossing: where the first difference of the column, optionally smoothed by
//    a box filter, changes sign from + to - nearest the maximum, interpolated linearly between
//    the two differences (Blais & Rioux, "Real-time numerical peak detector", Signal Processing
//    11(2), 1986, 145-155).
// A column without a detectable peak (empty, all zero, the maximum on the span's edge where a
// detector needs neighbours) gives nullopt.
#include <array>
#include <cstddef>
#include <optional>
#include <span>
#include <string_view>

namespace lts::calc {

// The sub-pixel peak detectors, rendered (this file) and in closed form (stripe_noise.hpp).
enum class PeakDetector { centre_of_gravity, gaussian_fit, zero_crossing };

// The detectors' names on the command line ("cog", "gauss", "zero"), one table.
struct PeakDetectorName {
  PeakDetector detector;
  std::string_view name;
};
inline constexpr std::array<PeakDetectorName, 3> kPeakDetectors{{
    {PeakDetector::centre_of_gravity, "cog"}, {PeakDetector::gaussian_fit, "gauss"}, {PeakDetector::zero_crossing, "zero"}}};
std::optional<PeakDetector> peak_detector_from_name(std::string_view name);
std::string_view to_string(PeakDetector d);            // its name in kPeakDetectors
PeakDetector parse_peak_detector(std::string_view s);  // "cog" | "gauss" | "zero"; throws std::invalid_argument

struct PeakOptions {
  // Centre of gravity: the threshold as a fraction of the column's maximum, in [0, 1).
  double cog_threshold_fraction = 0.5;
  // Zero-crossing: the half-width h of the box filter applied before the difference (2 h + 1
  // pixels; 0: none).
  int zero_smooth_half_width = 0;
};

// The options lts-sim runs the detectors with on a line of Gaussian sigma line_sigma_px on the
// sensor (and calc::peak_sigma_v_px models): the default threshold, and a box filter of half-width
// h = round(sigma / 2) before the zero-crossing's difference (0 below sigma = 1 px).
PeakOptions peak_options_for_line(double line_sigma_px);

// Threshold centre of gravity: c = sum_i i (I_i - T) / sum_i (I_i - T) over the contiguous run of
// pixels with I_i > T around the maximum, T = threshold_fraction * max I (Fisher & Naidu 1996, "centre
// of mass" with a threshold).
std::optional<double> peak_cog(std::span<const double> column, double threshold_fraction);

// 3-point Gaussian fit: with l = ln I at the maximum k and its neighbours,
// c = k + (l[k-1] - l[k+1]) / (2 (l[k-1] - 2 l[k] + l[k+1])) (Fisher & Naidu 1996, "Gaussian
// approximation"). Needs the three values > 0; a flat top (saturation) gives the middle of the flat
// run instead.
std::optional<double> peak_gauss3(std::span<const double> column);

// Derivative zero-crossing: with S the column box-filtered over 2 h + 1 pixels (clipped at the ends)
// and d_i = S[i+1] - S[i] (at i + 1/2), the sign change d_k > 0 >= d_{k+1} nearest the maximum of S
// gives c = k + 1/2 + d_k / (d_k - d_{k+1}) (Blais & Rioux 1986, linear interpolation).
std::optional<double> peak_zero_crossing(std::span<const double> column, int smooth_half_width);

// The selected detector.
std::optional<double> detect_peak(PeakDetector detector, std::span<const double> column,
                                  const PeakOptions& options = {});

}  // namespace lts::calc
