#pragma once
// The design optimizer (the lts-design job): which catalogue camera x lens pair, at what standoff,
// tilt, ROI rows, frame rate and scan speed, measures a part with the asked height resolution in
// the shortest cycle, verified by the occlusion-aware simulation.
//
// Search (DESIGN.md frames; the working point sits on the laser plane at the middle of the target
// surfaces' height range):
//  1. enumerate_pairs: camera x lens pairs the catalogue says fit (catalog::compatible);
//  2. size_pair: closed form (paper eqs. 12-14 and the triangulation model of DESIGN.md) -> a
//     starting design and its estimated cycle time, or the reason the pair cannot work;
//  3. refine_pair: NLopt COBYLA (constraints handled by the algorithm, not by penalties) over
//     [standoff_mm, tilt_deg] with the simulated ps_z, coverage and clearance (and ps_x <= px) as
//     constraints, at a cheap fidelity (frame stride, fewer laser samples). The ROI rows and the
//     frame rate follow from each simulation: the scan runs over the whole sensor and the rows are
//     the smallest centred ROI holding every target point it saw (fewer rows only cut coverage,
//     more only slow the camera); the cycle L/v + 2v/a falls with v = py * f up to sqrt(L a / 2),
//     so the best f is the least of the camera's limit at those rows, the axis's speed limit / py
//     and that optimum (the frame-rate and axis constraints are met exactly). The cycle time falls
//     monotonically with the frame rate, so a ragged 3-D search over rows is replaced by a smooth
//     2-D one whose objective is the cycle time at the rows the geometry needs;
//  4. verify: every ranked design is simulated again at full fidelity and checked.
// Libraries do no I/O: the reports are values; pareto_svg / pareto_csv return text.
// The steps themselves (size_pair, the Evaluator, refine_pair, ...) are internals, declared in
// optimize/src/detail.hpp; the tests and the benchmark include it from there.

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "lts/catalog/catalog.hpp"
#include "lts/catalog/input_error.hpp"
#include "lts/sim/mesh.hpp"
#include "lts/calc/stripe_noise.hpp"
#include "lts/sim/scene.hpp"
#include "lts/sim/simulator.hpp"

namespace lts::optimize {

enum class Rig { single, dual };
enum class Objective { cycle_time, price };
std::string_view to_string(Rig r);
std::string_view to_string(Objective o);

// Bad request (e.g. an unknown ID, pz <= 0): what() names the option. Bad input, so an
// lts::InputError (docs/ARCHITECTURE.md "Errors").
struct RequestError : InputError {
  using InputError::InputError;
};

// Fidelity of one simulation.
struct Fidelity {
  int max_frames = 0;        // 0: every frame; else frame_stride = ceil(frames / max_frames)
  int laser_samples = 0;     // 0: the laser's own
};

// DESIGN.md "Requirements: one meaning each": every resolution requirement is checked against the
// `quantile` (p95 by default) of the simulated per-point values, with sim::kRequirementTolerance,
// in the search, the verification and lts-sim alike.
struct DesignRequest {
  double pz_mm = 0;                     // height resolution asked (ps_z <= pz)
  std::optional<double> py_mm;          // profile spacing, speed / profile rate; default: py = ps_x
  std::optional<double> px_mm;          // lateral resolution limit (ps_x <= px), when given
  std::optional<double> ps_surface_mm;  // 3D spacing on the surface along the scan, when given
  double quantile = 0.95;               // the statistic of the resolution checks
  // The stripe's noise from physics at each design's working point (DESIGN.md "Stripe noise from
  // physics"): reported beside ps_z; with sigma_z_mm, a design whose binding sigma (the larger of
  // the speckle and the peak detector's sigma_z) exceeds it is dropped ("verified: sigma_z").
  std::optional<double> sigma_z_mm;
  std::optional<double> f_number;       // empty: each design's choose_aperture (depth of field)
  // Scheimpflug (DESIGN.md "Optics"): a design whose lens has a tilt adapter
  // (catalog::Lens::scheimpflug_adapter) tilts its sensor to focus on the laser plane; false: none does.
  bool scheimpflug = true;
  double speckle_contrast = 1.0;
  std::optional<double> snr;            // empty: each camera's light budget (calc::WellFillBudget)
  calc::PeakDetector peak = calc::PeakDetector::centre_of_gravity;
  double coverage_min = 0.99;           // of the target surface
  // "reachable" (surface a sensor can see, sim::CoverageSpec), "up", "all" or group names
  // (comma separated).
  std::string coverage_target = "reachable";
  Rig rig = Rig::single;
  std::vector<std::string> camera_ids;  // empty: every camera
  std::vector<std::string> lens_ids;    // empty: every lens
  // empty: each design's laser chosen from the catalogue (DESIGN.md "Choosing the laser"); an ID
  // forces that laser on every design
  std::string laser_id;
  std::string axis_id;                  // empty: each linear/conveyor axis, the best per pair
  // Camera filters: mono sensors only, global shutters only, these vendors only (empty: any).
  bool mono_only = false, global_shutter_only = false;
  std::vector<std::string> vendors;
  // Ranking: at most this many designs per camera model (0: every lens variant).
  int per_camera = 1;
  Objective objective = Objective::cycle_time;
  int top = 10;
  std::uint64_t seed = 1;
  sim::HousingSpec housing{Eigen::Vector3d(40, 40, 90), 5.0};  // per camera (and laser)
  double fov_margin = 1.05;             // the camera's X coverage / the part's width
  // The station's limits (all printed by lts-design): camera standoff from the working point,
  // tilt of its axis from the laser plane, the camera's largest view angle and the laser's largest
  // incidence angle to the surface normal (90: none), and the envelope box the camera(s) and
  // laser, with their housings, must fit in: x and y centred on the working point, z from the
  // table up (rig frame; 0 0 0: no envelope).
  double standoff_min_mm = 50, standoff_max_mm = 1000;
  double tilt_min_deg = 10, tilt_max_deg = 75;
  double view_max_deg = 90, incidence_max_deg = 90;
  Eigen::Vector3d envelope_mm{1500, 1500, 1200};
  int threads = 0;                      // simulator threads (0: all cores)
  std::size_t max_memory_bytes = 0;     // a simulation estimated above this is refused (0: MemAvailable only)
  // Part orientation on the table: "auto" (narrower horizontal side along the laser line),
  // "as-is" (the CAD frame's X along the line), "rotate" (turned 90 deg about Z).
  std::string orient = "auto";
  // Search effort.
  int screen_pairs = 16;                // pairs screened by one cheap simulation (best estimates first)
  int refine_pairs = 6;                 // screened pairs refined with NLopt
  int max_evals = 30;                   // NLopt evaluations per pair
  // NLopt algorithm: "cobyla" (constraints in the algorithm), "bobyqa" or "direct-l" (each inside
  // NLopt's augmented Lagrangian, AUGLAG, which carries the constraints), "isres" (global,
  // constrained). docs/BENCHMARKS.md compares them.
  std::string algorithm = "cobyla";
  bool refine = true;                   // false: closed-form design, verified only
  Fidelity search{120, 384};
  Fidelity verify{0, 0};
  // Progress: fraction done in [0, 1] and what is being done.
  std::function<void(double, const std::string&)> progress;

  // Validates the request's values (lengths, angles, ranges, names of choices) before anything
  // heavy is loaded; with the catalogue also every ID and vendor it names. Throws RequestError
  // naming the option. run_design calls check(devices) itself.
  void check() const;
  void check(const catalog::Catalog& devices) const;
};

// The part as the optimizer sees it, placed on the table (centred in X and Y, bottom at Z = 0).
struct PartInfo {
  sim::Placement placement;
  Eigen::AlignedBox3d table_bounds;
  double width_x_mm = 0, length_y_mm = 0;
  double target_z_min_mm = 0, target_z_max_mm = 0;  // height range of the target surfaces
  Eigen::Vector3d working_point_mm = Eigen::Vector3d::Zero();  // rig frame at the scan's middle
};
// The resolved devices of one candidate.
struct Pair {
  const catalog::Camera* camera = nullptr;
  const catalog::Lens* lens = nullptr;
  // The laser line's sampling pitch on the sensor, pixels (calc::line_pitch: 2 x 2 for a red or
  // blue Bayer channel, 1 x 2 green, 1 x 1 mono; DESIGN.md "Colour sensors").
  int line_pitch_u_px = 1, line_pitch_v_px = 1;
  std::string label() const;  // "camera + lens"
};

// One concrete station configuration.
struct Design {
  std::string camera_id, lens_id, laser_id, axis_id;
  int cameras = 1;             // 2 for the dual rig (sides -y and +y)
  int side = -1;               // single rig: the camera's side of the laser plane (-1: -y, +1: +y)
  double standoff_mm = 0;
  double tilt_deg = 0;
  int roi_first = 0, roi_rows = 0;
  double frame_rate_hz = 0;
  double speed_mm_s = 0;
  double accel_mm_s2 = 0;      // 0: infinite
  double laser_height_mm = 0;  // laser origin above the working point
  double laser_fan_deg = 0;
  double laser_wavelength_nm = 0;  // 0: no catalogue laser (a colour camera assumes 660 nm)
  // The light budget (DESIGN.md "Light budget") at this standoff, with the lens at the aperture
  // chosen at sizing (choose_aperture, or --f-number): the exposure filling half the full well at
  // the line's peak; 0 without a laser.
  double exposure_us = 0;
  // Scheimpflug (DESIGN.md "Optics"): the sensor tilted to put the plane of focus on the laser plane
  // (the lens has a tilt adapter and the request allows it); the tilt is scheimpflug_deg(design, pair).
  bool scheimpflug = false;
  double line_width_mm = 0;    // the laser line's 1/e^2 width at the surface (0: no catalogue laser)
};

// The sensor tilt of a design, degrees: calc::scheimpflug_tilt_deg(m, tilt) of the thin lens
// focused at the standoff where design.scheimpflug, else 0 (the scene's camera scheimpflug_deg).
double scheimpflug_deg(const Design& design, const Pair& pair);
// The rolling shutter's skew along the scan over the design's ROI (DESIGN.md "Rolling shutter"):
// calc::rolling_skew_mm(speed, the camera's row_time_us, ROI rows); 0 for a global shutter.
double rolling_skew_mm(const Design& design, const Pair& pair);

// The design's aperture (DESIGN.md "Optics"): the smallest F-number within the lens' range whose
// depth of field, for a circle of confusion of one pixel, holds the laser-plane points of the
// target's height range within the ROI (a point h above the working point lies at camera depth
// d - h cos(tilt)); covers is false where even the lens' f_number_max does not (the simulation
// then counts the blurred points as not measured). dof_far_mm may be +infinity.
// With the sensor tilted (Design::scheimpflug) the laser plane is the plane of focus: only the
// line's thickness across it needs depth, w / 2 either side, which at the working point is
// (w / 2) / sin(tilt) along the axis; so in practice the lens' widest aperture.
struct Aperture {
  double f_number = 0;
  double dof_near_mm = 0, dof_far_mm = 0;
  bool covers = true;
};
Aperture choose_aperture(const Design& design, const Pair& pair, const PartInfo& part);

// What a design achieves: closed form (estimate) or simulated.
struct Performance {
  // Simulated: at DesignRequest::quantile (p95 by default) over the points; ps_y is the profile
  // spacing (speed / profile rate), ps_surface the 3D spacing on the surface along the scan.
  double ps_x_mm = 0, ps_y_mm = 0, ps_z_mm = 0, ps_surface_mm = 0;
  double envelope_excess_mm = 0;                 // how far a device sticks out of the envelope
  double coverage = 0;                           // fraction of the target area
  double clearance_mm = 0;
  bool collision = false;
  double cycle_time_s = 0;
  std::size_t points = 0, frames = 0;
  // Simulated: the rows of the smallest centred ROI (roi_first = (vres - rows) / 2) that holds
  // every target point the scan saw (0: none seen); a scan over the whole sensor so tells the ROI
  // a geometry needs.
  int rows_needed = 0;
  bool simulated = false;
  double seconds = 0;  // simulation wall time
};

struct Candidate {
  Pair pair;
  Design design;
  Performance estimate;                 // closed form
  std::optional<Performance> searched;  // the search's best (cheap fidelity)
  std::optional<Performance> verified;  // full fidelity (absent: the search showed it infeasible)
  bool feasible = false;                // verified and every constraint met
  std::string violation;                // the first constraint missed, when not feasible
  std::optional<double> price_eur;      // camera + lens (x2 for dual) + laser + axis, when all known
  // Speckle and peak-detector sigma_z at the working point, beside the verified ps_z (or the
  // estimate's), and which of pixel, peak and speckle binds (stripe_figures).
  calc::WorkingPointNoise stripe;
  int simulations = 0;                  // cheap + full, for this pair
  double search_seconds = 0, verify_seconds = 0;  // simulation wall time
  int nlopt_evals = 0;
  std::string nlopt_result;
  // The search's progress: (simulations so far, best feasible cycle time so far at the search
  // fidelity), one entry per improvement (the benchmark counts simulations to within 1%).
  std::vector<std::pair<int, double>> search_trace;
};

struct ParetoPoint {
  std::string pair;
  double pz_target_mm = 0;
  double ps_z_mm = 0;
  double cycle_time_s = 0;
  bool verified = false;
  bool on_front = false;
};

struct DesignReport {
  std::vector<Candidate> ranked;                 // feasible, best first (at most top)
  std::vector<Candidate> infeasible;             // refined but failed verification
  std::map<std::string, int> dropped;            // reason -> pairs
  std::map<std::string, int> filtered;           // reason -> cameras left out by the filters
  // The coverage target: its area and, for "reachable", the part surface outside it (mm2).
  double target_area_mm2 = 0, unreachable_area_mm2 = 0;
  // When nothing is feasible: the candidate the message names (its scene is what --out writes).
  std::optional<Candidate> nearest;
  int pairs_considered = 0, pairs_sized = 0, pairs_refined = 0;
  int simulations = 0;
  double seconds = 0, search_seconds = 0, verify_seconds = 0, build_seconds = 0;
  PartInfo part;
  std::vector<ParetoPoint> pareto;
  // When nothing is feasible: the binding constraint and the nearest miss, one line.
  std::string no_feasible_message;
};

// The ranking's order (DESIGN.md "Stripe noise from physics", "The binding limit"): a design whose
// stripe noise stays within pz (noise_above_pz false: its binding sigma_z, the larger of the peak
// detector's and the speckle's, at most pz with the requirements' tolerance) before one whose noise
// exceeds it; those within pz in objective order (cycle time, or price then cycle time), those
// above it by their sigma_z, the nearest to pz first (then the objective).
bool noise_above_pz(const Candidate& c, const DesignRequest& q);
bool ranks_before(const Candidate& a, const Candidate& b, const DesignRequest& q);

// The whole job: the pipeline of optimize/src/run.cpp (check, devices, enumerate, build, size,
// screen, refine, fill, rank, front, explain). Throws RequestError for a bad request
// (DesignRequest::check), sim::InputError for a simulation that cannot fit in memory.
DesignReport run_design(const sim::Mesh& part_cad, const catalog::Catalog& devices,
                        const DesignRequest& request);

// The stripe's noise of a design at its working point (standoff, tilt; a flat part under the
// laser): speckle from the laser's wavelength and the lens' aperture, the peak detector from the
// laser's line width seen on the sensor and the SNR (the request's, else the camera's light
// budget), beside ps_z_mm. Without a laser only the pixel figure.
calc::WorkingPointNoise stripe_figures(const Pair& pair, const Design& design, const catalog::Laser* laser,
                                       double ps_z_mm, const DesignRequest& request, const PartInfo& part);

// The coverage target of the request ("reachable", "up", "all", or group names) as the
// simulator's spec.
sim::CoverageSpec coverage_spec(const DesignRequest& request);

// The scene a design is (sim::Scene, ready for the simulator or scene_to_toml).
sim::Scene make_scene(const Design& design, const Pair& pair, const PartInfo& part,
                      const DesignRequest& request, const std::filesystem::path& part_mesh);

// The speed-accuracy front as CSV and SVG text (points marked on_front by run_design).
std::string pareto_csv(const std::vector<ParetoPoint>& points);
// The SVG names every point in the picture (labels placed so they do not overlap where there is
// room) and rings the point of `chosen` (a pair label, e.g. the winner's; empty: none).
std::string pareto_svg(const std::vector<ParetoPoint>& points, double pz_mm, const std::string& chosen = "");

}  // namespace lts::optimize
