// Sub-pixel peak detectors (lts/calc/peak_detect.hpp; Fisher & Naidu 1996, Blais & Rioux 1986).
#include "lts/calc/peak_detect.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace lts::calc {

namespace {

// The index of the column's first maximum.
std::size_t argmax(std::span<const double> c) {
  return static_cast<std::size_t>(std::max_element(c.begin(), c.end()) - c.begin());
}

}  // namespace

std::optional<PeakDetector> peak_detector_from_name(std::string_view name) {
  for (const auto& d : kPeakDetectors)
    if (d.name == name) return d.detector;
  return std::nullopt;
}

std::string_view to_string(PeakDetector d) {
  for (const auto& n : kPeakDetectors)
    if (n.detector == d) return n.name;
  return "cog";
}

PeakDetector parse_peak_detector(std::string_view s) {
  if (const auto d = peak_detector_from_name(s)) return *d;
  throw std::invalid_argument("peak detector must be one of \"cog\", \"gauss\", \"zero\" (got \"" + std::string(s) + "\")");
}

PeakOptions peak_options_for_line(double line_sigma_px) {
  PeakOptions po;
  po.zero_smooth_half_width = static_cast<int>(std::lround(0.5 * line_sigma_px));
  return po;
}

std::optional<double> peak_cog(std::span<const double> column, double threshold_fraction) {
  if (column.empty()) return std::nullopt;
  const std::size_t k = argmax(column);
  const double peak = column[k];
  if (!(peak > 0)) return std::nullopt;
  const double t = threshold_fraction * peak;
  // The contiguous run above the threshold around the maximum.
  std::size_t lo = k, hi = k;
  while (lo > 0 && column[lo - 1] > t) --lo;
  while (hi + 1 < column.size() && column[hi + 1] > t) ++hi;
  double sw = 0, swi = 0;
  for (std::size_t i = lo; i <= hi; ++i) {
    const double w = column[i] - t;
    sw += w;
    swi += w * static_cast<double>(i);
  }
  if (!(sw > 0)) return std::nullopt;
  return swi / sw;
}

std::optional<double> peak_gauss3(std::span<const double> column) {
  if (column.size() < 3) return std::nullopt;
  const std::size_t k = argmax(column);
  if (!(column[k] > 0)) return std::nullopt;
  // A flat top (a saturated line): the middle of the run at the maximum.
  std::size_t k_end = k;
  while (k_end + 1 < column.size() && column[k_end + 1] == column[k]) ++k_end;
  if (k_end > k) return 0.5 * static_cast<double>(k + k_end);
  if (k == 0 || k + 1 >= column.size()) return std::nullopt;
  const double a = column[k - 1], b = column[k], c = column[k + 1];
  if (!(a > 0 && b > 0 && c > 0)) return std::nullopt;
  const double la = std::log(a), lb = std::log(b), lc = std::log(c);
  const double den = la - 2 * lb + lc;
  if (!(den < 0)) return static_cast<double>(k);  // b is the strict maximum, so den < 0 unless rounding
  return static_cast<double>(k) + (la - lc) / (2 * den);
}

std::optional<double> peak_zero_crossing(std::span<const double> column, int smooth_half_width) {
  const std::size_t n = column.size();
  if (n < 3) return std::nullopt;
  // The box filter, clipped at the ends (a prefix sum).
  std::vector<double> s(column.begin(), column.end());
  if (smooth_half_width > 0) {
    std::vector<double> prefix(n + 1, 0.0);
    for (std::size_t i = 0; i < n; ++i) prefix[i + 1] = prefix[i] + column[i];
    const std::size_t h = static_cast<std::size_t>(smooth_half_width);
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t lo = i >= h ? i - h : 0, hi = std::min(n - 1, i + h);
      s[i] = (prefix[hi + 1] - prefix[lo]) / static_cast<double>(hi + 1 - lo);
    }
  }
  const std::size_t m = argmax(s);
  if (!(s[m] > 0)) return std::nullopt;
  // The + to - sign change of d nearest the maximum m of S (where S rises into m and falls after
  // it, k = m - 1; the neighbours of k cover ties and plateaus).
  auto d = [&](std::size_t i) { return s[i + 1] - s[i]; };
  std::optional<double> best;
  const std::size_t k_lo = m >= 2 ? m - 2 : 0, k_hi = std::min(m + 1, n - 3);  // d(k + 1) needs k + 2 < n
  for (std::size_t k = k_lo; k <= k_hi; ++k) {
    const double d0 = d(k), d1 = d(k + 1);
    if (!(d0 > 0 && d1 <= 0)) continue;
    const double c = static_cast<double>(k) + 0.5 + d0 / (d0 - d1);
    if (!best || std::abs(c - static_cast<double>(m)) < std::abs(*best - static_cast<double>(m))) best = c;
  }
  return best;
}

std::optional<double> detect_peak(PeakDetector detector, std::span<const double> column, const PeakOptions& options) {
  switch (detector) {
    case PeakDetector::centre_of_gravity: return peak_cog(column, options.cog_threshold_fraction);
    case PeakDetector::gaussian_fit: return peak_gauss3(column);
    case PeakDetector::zero_crossing: return peak_zero_crossing(column, options.zero_smooth_half_width);
  }
  return std::nullopt;
}

}  // namespace lts::calc
