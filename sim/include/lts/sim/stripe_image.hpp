#pragma once
// The radiometric stripe image and the sub-pixel peak detection run on it (DESIGN.md "Stripe
// image and peak detectors"): per observation (one image column of one frame), the laser line's
// Gaussian profile across v at its projected width, its peak in electrons from a light budget,
// shot noise (Poisson), read noise (Gaussian), saturation at the full well and quantisation to the
// camera's bit depth; then a detector of lts/calc/peak_detect.hpp finds the line's centre on it.
// Only the columns the line crosses are rendered, each over a window of rows around the line
// (the detector's search window), so memory is a few hundred bytes per thread, not an image.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "lts/calc/peak_detect.hpp"
#include "lts/calc/speckle.hpp"
#include "lts/calc/speckle_2d.hpp"
#include "lts/calc/stripe_noise.hpp"
#include "lts/catalog/catalog.hpp"
#include "lts/sim/scene.hpp"
#include "lts/sim/simulator.hpp"

namespace lts::sim {

// The laser side of the light budget.
struct StripeLaser {
  double power_mw = 10;        // optical output (default when no catalogue laser)
  double wavelength_nm = 660;
  double line_width_mm = 0.1;  // 1/e^2 full width of the sheet
  // The width against the distance from the laser ([mm, mm], distance ascending; the catalogue's
  // line_width_vs_distance): linear between entries, constant beyond; empty: line_width_mm.
  std::vector<std::pair<double, double>> width_vs_distance;
  double width_at_mm(double distance_mm) const;
};

// One camera's side: optics and sensor (defaults where the catalogue publishes nothing).
struct StripeCamera {
  double pixel_um = 0;
  double f_number = 4;         // the camera's f_number (its aperture), else the lens' f_number_min (its widest)
  double qe = 0.5;             // at the laser's wavelength (catalogue qe_pct, interpolated)
  // the sensor's defaults are the physics noise model's (calc::WellFillBudget): one sensor for both
  double full_well_e = calc::WellFillBudget{}.full_well_e;
  double read_noise_e = calc::WellFillBudget{}.read_noise_e;
  int bit_depth = 8;
};


struct StripeSpec {
  StripeLaser laser;
  std::vector<StripeCamera> cameras;  // one per scene camera
  double reflectance = 0.5;           // Lambertian albedo of the part
  double exposure_us = 100;
  double peak_electrons = 0;          // > 0: the line's peak (e per pixel) everywhere, no light budget
  bool speckle = false;               // [stripe] speckle: each column's profile times a speckle pattern
  SpeckleModel speckle_model = SpeckleModel::screen_2d;  // [stripe] speckle_model (lts/sim/scene.hpp)
  // The 2D screen's grid ([stripe] speckle_grid): false ("coarse", the default) samples no finer
  // than min(1/4 px, 1 / (2 f_c)), at most 4 x 4 per pixel while the speckle is at least half a
  // pixel; true ("exact") samples the intensity at its Nyquist rate 1 / (4 f_c) and the line at
  // d <= sigma_geom (DESIGN.md "Speckle simulation").
  bool speckle_exact_grid = false;
};

// The scene's stripe parameters from its catalogue devices (laser by [[laser]] laser = ID, each
// camera's sensor and lens), the documented defaults elsewhere.
StripeSpec stripe_spec(const Scene& scene, const catalog::Catalog& devices);

// The line's profile across one column: I(v) = peak_e exp(-(v - v_px)^2 / (2 sigma_px^2)),
// electrons per pixel of height (a pixel's signal is its integral over the pixel).
struct ColumnProfile {
  double v_px = 0;
  double sigma_px = 1;
  double peak_e = 0;
  // For the speckle (DESIGN.md "Speckle simulation"): the sheet's own sigma seen at the column
  // (sigma_px without the lens's blur), and the pupil's coherent cut-off on the sensor, cycles per
  // pixel: sin u' / lambda x pitch, sin u' = (f / N) / (2 b) the image-side half-angle (b the
  // principal distance; Abbe's sine condition: sin u_obs / m). 0: unknown.
  double sigma_geom_px = 0;
  double cutoff_per_px = 0;
};

// The profile of observation o (its hit, range, incidence and projection; DESIGN.md).
ColumnProfile column_profile(const Observation& o, const std::vector<CameraModel>& cameras, const LaserModel& laser,
                             const Trajectory& trajectory, const Simulator& simulator, const StripeSpec& spec);

// The rows a column's window covers: [first, first + count), within the camera's ROI.
struct RowWindow {
  int first = 0, count = 0;
};
RowWindow row_window(const ColumnProfile& p, const CameraModel& cam);

// Renders the window's pixels in digital numbers (0 .. 2^bits - 1) into out (size count): signal
// electrons from the pixel integral of the profile (times gain[j] where gain is given: the
// speckle), Poisson shot noise, Gaussian read noise, clipped to [0, full well], quantised. The
// draws are pure functions of (key, point, row): the noise streams of lts/sim/noise.hpp.
void render_column(const ColumnProfile& p, const StripeCamera& sensor, const RowWindow& w, std::uint64_t key,
                   std::uint64_t point, std::span<double> out, std::span<const double> gain = {});

// The speckle's gain per row of the window (DESIGN.md "Speckle simulation"): lts/calc/speckle.hpp's
// 1D screen of the column (the sheet's sigma_geom_px, the cut-off cutoff_per_px, a grid of at most
// 1/4 pixel), the speckled intensity over its ensemble mean, each integrated over the row's pixel.
// The screen's phases and amplitudes are uniforms of noise.hpp's counter-based generator, pure
// functions of (key, point, sample). All 1 where the profile has no cut-off. gain: size w.count.
// imager and scratch: per-thread workspace.
void speckle_gains(const ColumnProfile& p, const RowWindow& w, std::uint64_t key, std::uint64_t point,
                   calc::SpeckleImager& imager, std::vector<double>& scratch, std::span<double> gain);

// One camera's frame as the detector sees it (lts-sim [output] images): every observation of the
// frame rendered as detect_lines renders it (the same draws, so the same digital numbers), the
// windows' pixels placed in the image (where two windows overlap, the brighter value); pixels
// outside every window 0 (no dark signal, no read noise there). dn: row-major, width x height; a
// sensor of more than 16 bits keeps its 16 most significant (bit_depth then 16).
struct FrameImage {
  int width = 0, height = 0, bit_depth = 8;
  std::vector<std::uint16_t> dn;
};
FrameImage render_frame(const ScanResult& ideal, const std::vector<CameraModel>& cameras, const LaserModel& laser,
                        const Trajectory& trajectory, const Simulator& simulator, const StripeSpec& spec,
                        std::uint64_t seed, int frame, int camera);

// A Poisson deviate of mean mu, a pure function of (key, index): inversion (Knuth, TAOCP vol. 2,
// 3.4.1) below mu = 32, else the normal approximation round(mu + sqrt(mu) z) (its variance mu).
double poisson_deviate(double mu, std::uint64_t key, std::uint64_t index);

// What the rendered columns were like, besides their centres (DESIGN.md "Stripe image and peak
// detectors"): how many were rendered, how many reached the sensor's full scale in some pixel (the
// well clipped the line's top, so a detector sees a plateau: shorten the exposure or lower the
// power), and the median of the line's sigma on the sensor (a line much narrower than a pixel falls
// mostly in one pixel and the sub-pixel detectors lock towards pixel centres).
struct LineDiagnostics {
  std::size_t columns = 0, saturated = 0;
  double sigma_median_px = 0;
};

// The detected line centre (v, px) of every observation, rendered and detected; NaN where the
// detector finds no peak. seed: the scene's noise seed. diagnostics: filled when given.
std::vector<double> detect_lines(const ScanResult& ideal, const std::vector<CameraModel>& cameras,
                                 const LaserModel& laser, const Trajectory& trajectory, const Simulator& simulator,
                                 const StripeSpec& spec, calc::PeakDetector detector, std::uint64_t seed,
                                 LineDiagnostics* diagnostics = nullptr);

// Simulator::measure_range with the detected v in place of the ideal one: the point triangulated
// from (u, v_detected) (a 3D camera's v rounded to its step), plus the frame effects of `noise`
// (eq. 11, desynchronisation) drawn as measure_range draws them; the point effect of eq. 7 is not
// added (the image's noise takes its place). Where v_detected is NaN (no peak) the point keeps its
// ideal v.
void measure_range_detected(const Simulator& simulator, const ScanResult& ideal, const std::vector<CameraModel>& cameras,
                            const LaserModel& laser, const Trajectory& trajectory, const NoiseSpec& noise,
                            std::uint64_t seed, const std::vector<double>& v_detected, std::size_t first,
                            std::size_t last, MeasuredPoint* out);

// The detection error per observation, v_detected - v_ideal (px; NaN: no peak), and its summary.
std::vector<double> peak_errors_px(const ScanResult& ideal, const std::vector<double>& v_detected);
struct PeakErrorStats {
  double median_abs_px = 0, p95_abs_px = 0;  // of |error| over the columns with a peak
  double mean_px = 0;                        // the signed mean (the detector's bias)
  std::size_t detected = 0, missed = 0;
};
PeakErrorStats peak_error_stats(const std::vector<double>& errors_px);

// The key of the stripe image's noise (outside the noise table's streams, noise.hpp).
std::uint64_t stripe_noise_key(std::uint64_t seed);

}  // namespace lts::sim
