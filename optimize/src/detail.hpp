#pragma once
// The design search's steps: internals of lts_optimize, not part of its public API
// (lts/optimize/design.hpp). Declared here so the library's files share them and the tests
// (tests/optimize) and the benchmark (bench/bench_design.cpp) can reach each step; both add
// optimize/src to their include path. run.cpp chains them into run_design's stages.

#include <array>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "lts/calc/sensor.hpp"
#include "lts/optimize/design.hpp"

namespace lts::optimize {

// Centres the part: translate = -(centre x, centre y, min z) of its CAD bounds.
sim::Placement centred_placement(const sim::Mesh& part, const std::string& orient = "auto");


// Geometry of the part on the table, from a built simulator.
PartInfo part_info(const sim::Simulator& simulator, const sim::Placement& placement);

struct Enumeration {
  std::vector<Pair> pairs;
  std::map<std::string, int> dropped;
  std::map<std::string, int> filtered;  // cameras left out by --mono, --global-shutter, --vendor
};
// Camera x lens pairs that fit, narrowed by the request's IDs. Throws RequestError for unknown IDs.
Enumeration enumerate_pairs(const catalog::Catalog& devices, const DesignRequest& request);

// Closed-form sizing of one pair: a design (standoff from eq. 13 or the lens MOD, tilt from the
// triangulation model with a 3% margin on pz, ROI rows for the height range, the camera's frame
// rate at that ROI, speed = py * frame rate within the axis), or the reason it cannot work.
struct Sizing {
  std::optional<Design> design;
  Performance estimate;
  std::string reason;               // why not, when !design (the dropped table's key)
  std::string detail;               // the reason with its numbers (the nearest-miss message)
  double miss = 0;                  // how far off: the binding quantity / its limit (> 1), when !design
  double best_ps_z_mm = 0;          // the finest ps_z this pair can reach (nearest-miss report)
  double best_ps_z_standoff_mm = 0;
};
// The exposure (us) of a pair's light budget (DESIGN.md "Light budget") at standoff d_mm with the
// laser laser_distance_mm above the surface: the lens at f_number (the design's aperture,
// choose_aperture at sizing), the thin lens focused at d (m = f / (d - f)), the
// camera's QE at the laser's wavelength and full well, or the documented defaults.
double exposure_us(const Pair& pair, const catalog::Laser& laser, double d_mm, double laser_distance_mm,
                   double f_number);
// A sized design's exposure carried to standoff d_mm: (1 + m)^2 of the camera equation.
double exposure_at_us(const Design& sized, const Pair& pair, double d_mm);
// The highest frame rate of a geometry: the camera's readout rate and, with a light budget
// (exposure_us > 0), the motion blur limit speed * exposure <= py / 2, i.e.
// fps <= calc::kMaxBlurOfPy / exposure (which also keeps the exposure within the frame time).
double frame_rate_cap_hz(double readout_hz, double exposure_us);

Sizing size_pair(const Pair& pair, const catalog::Laser* laser, const catalog::Axis* axis,
                 const PartInfo& part, const DesignRequest& request);

// Closed-form cycle time of a linear pass over length_mm at speed v with acceleration a:
// L/v + 2 v/a (a = 0: infinite acceleration).
double cycle_time_s(double length_mm, double speed_mm_s, double accel_mm_s2);

// How far the camera(s) and the laser, each with its housing box (axis-aligned in the rig frame,
// centred on the device's centre), reach outside the request's envelope (mm; <= 0: inside).
double envelope_excess_mm(const Design& design, const PartInfo& part, const DesignRequest& request);

// Coverage radius for a cheap fidelity: 1.5 x the largest of its profile spacing (length /
// max_frames), the design's profile spacing py (speed / frame rate; a sparse scan is traced frame
// by frame) and its laser sample spacing at the working point.
double search_coverage_radius_mm(const PartInfo& part, const Design& design, const Fidelity& fidelity);

// Simulates a design (one fidelity) with a prebuilt simulator.
// A cheap fidelity traces every n-th frame and fewer laser samples, so its coverage needs a
// radius matching that coarser sampling: the scan is given search_coverage_radius_mm
// (sim::ScanOptions::coverage_radius_mm), and the full fidelity uses the simulator's own radius,
// so one simulator serves both.
struct Evaluator {
  const sim::Simulator* simulator = nullptr;
  const PartInfo* part = nullptr;
  const DesignRequest* request = nullptr;
  Performance evaluate(const Design& design, const Pair& pair, const Fidelity& fidelity,
                       int* simulations = nullptr) const;
};

// The worst scaled constraint of a simulated design (ps_z / pz - 1, coverage deficit / coverage,
// 1 for no points or a collision): <= 0 when those hold; what the screen orders pairs by.
double screen_violation(const Performance& p, const DesignRequest& request);

// A single camera may sit on either side of the laser plane; what it sees differs where the part
// shadows itself (the blade's root platform hides the root from one side). Simulates the design
// on both sides (cheap fidelity) and returns the side with the smaller screen_violation and that
// violation (+inf when both fail to simulate). A dual rig keeps its side (one simulation).
std::pair<int, double> choose_side(const Design& design, const Pair& pair, const Evaluator& evaluator,
                                   int* simulations = nullptr);

// Checks a simulated performance against the request: empty when every constraint holds, else the
// first missed ("ps_z 0.023 > pz 0.02 mm", "coverage 0.97 < 0.99", ...); with all, every missed
// one, joined by ", ".
std::string check_constraints(const Performance& p, const Design& d, const Pair& pair,
                              const catalog::Axis* axis, const DesignRequest& request, bool all = false);

// The name of the constraint a check_constraints text starts with ("ps_z p95 0.0203 mm > pz ..." ->
// "ps_z", "no points measured (search)" -> "no points measured"): the dropped table's labels.
std::string constraint_kind(const std::string& violation);

// The search space of a sized pair, x = [standoff_mm, tilt_deg, roi_rows, frame_rate_hz]
// (roi_rows continuous: a design uses ceil(rows), and the frame-time model is interpolated between
// integer row counts so the relaxation is continuous). NLopt searches the standoff and tilt ranges
// (refine_pair); its rows follow from each simulation (rows_needed), no fewer than lo[2]; the
// benchmark's dense grid spans all of it.
struct SearchBox {
  std::array<double, 4> lo{}, hi{}, x0{};
};
SearchBox search_box(const Pair& pair, const Sizing& sizing, const PartInfo& part,
                     const DesignRequest& request);
// The design at x (rows rounded up, frame rate as given, speed = py * frame rate with py the
// request's or ps_x at that standoff).
Design design_at(const Pair& pair, const Sizing& sizing, const std::array<double, 4>& x,
                 const DesignRequest& request);
// The camera's highest frame rate at a continuous row count (linear in frame time between
// integers; equals Camera::max_frame_rate_hz at integers).
double max_frame_rate_hz(const catalog::Camera& camera, double rows);
// The frame rate that minimises the cycle time at x's standoff and rows (x[3] unused): the least
// of the camera's rate at the rows, the blur limit of the sizing's exposure carried to the standoff
// (frame_rate_cap_hz), the axis' speed / py and the cycle's optimum sqrt(L a / 2) / py. NLopt's
// frame rate at each point, and rechoose_laser's for a refined design.
double best_frame_rate(const Pair& pair, const Sizing& sizing, const std::array<double, 4>& x,
                       const catalog::Axis* axis, const PartInfo& part, const DesignRequest& request);
// A design at its final integers, the closed form's frame rate (size_pair's rule): rows within the
// sensor, centred; the frame rate no more than the camera's at those rows and the blur limit of its
// exposure (frame_rate_cap_hz); the speed py x frame rate within the axis (the frame rate lowered
// to match). An infinite frame rate is set to that limit.
Design finalize_design(Design design, const Pair& pair, const catalog::Axis* axis, const DesignRequest& request);
// The closed-form speed objective at x: cycle time of the pass (s).
double cycle_time_at(const Pair& pair, const Sizing& sizing, const std::array<double, 4>& x,
                     const PartInfo& part, const DesignRequest& request);

// NLopt refinement of one sized pair (cheap fidelity), then full-fidelity verification with up to
// two repair steps. The result's feasible flag is set from the verified simulation. When the
// search finds no design within 2% of every constraint, the full-fidelity run is skipped (the
// candidate is infeasible, its violation says "(search)").
// warm: a design of the same pair tuned with another laser (retune_for_laser): its side kept, the
// search starts at its standoff and tilt with the second round only (its smaller simplex; rows and
// frame rate at each point as always); without refinement its standoff, tilt and rows at this
// sizing's closed-form frame rate (finalize_design) are what is verified.
Candidate refine_pair(const Pair& pair, const Sizing& sizing, const catalog::Axis* axis,
                      const Evaluator& evaluator, const Design* warm = nullptr);

// The speed-accuracy front: marks on_front the points no other beats in both ps_z and cycle time.
void mark_pareto_front(std::vector<ParetoPoint>& points);

// The devices that do not depend on the pair: the laser candidates (the request's --laser alone,
// else every catalogue laser, each pair then fitted with the one choose_laser picks; {nullptr}
// when the catalogue has none: no light budget, 660 nm) and axes (the request's, or every
// linear/conveyor axis; {nullptr} when the catalogue has none: speed unlimited). Throws
// RequestError for an unknown or unsuitable ID.
struct Devices {
  std::vector<const catalog::Laser*> lasers;
  std::vector<const catalog::Axis*> axes;
};
Devices resolve_devices(const catalog::Catalog& devices, const DesignRequest& request);

// The pair as it sees a laser: a colour camera samples the line on the Bayer channel of the
// laser's wavelength (calc::line_pitch; 660 nm without a laser), a mono camera every pixel.
Pair with_laser(Pair pair, const catalog::Laser* laser);

// The price of a design's devices: camera + lens (x cameras) + laser + axis; empty when the
// camera's or the lens' price is unknown (an unpriced laser or axis adds nothing).
std::optional<double> price_of(const Pair& pair, int cameras, const catalog::Laser* laser, const catalog::Axis* axis);

// The objective's order of two designs: cycle time, or price (unknown prices last) then cycle time.
bool objective_before(Objective o, double t1, std::optional<double> p1, double t2, std::optional<double> p2);

// What the ranking orders a design by (ranks_before): the binding sigma_z of its stripe (the
// larger of speckle and peak), its cycle time and its price.
struct RankFigures {
  double sigma_z_mm = 0;
  double cycle_time_s = 0;
  std::optional<double> price_eur;
};
bool ranks_before(const RankFigures& a, const RankFigures& b, const DesignRequest& request);
// The builder's order of one pair's lasers (choose_laser, rechoose_laser, retune_for_laser): the
// ranking's (ranks_before), ties to the least sigma_z.
bool laser_before(const RankFigures& a, const RankFigures& b, const DesignRequest& request);

// A pair sized with one laser and its best axis (the objective's order over the axes), with that
// design's stripe figures at the sized working point (stripe_figures with the estimate's ps_z).
struct Sized {
  Pair pair;                                 // with_laser(pair, laser)
  Sizing sizing;
  const catalog::Laser* laser = nullptr;
  const catalog::Axis* axis = nullptr;
  std::optional<double> price;
  calc::WorkingPointNoise stripe;
  RankFigures figures() const { return {stripe.sigma_z_mm, sizing.estimate.cycle_time_s, price}; }
};

// The laser a station builder fits to a pair (DESIGN.md "Choosing the laser"): the pair is sized
// with each candidate laser in turn (size_pair places each laser so that its own fan covers the
// part, at its own focus distance or higher, and takes the light budget of its own power, so every
// candidate's geometry, exposure and frame rate are its own, not the first laser's), with each of
// the axes (the objective's best kept); of the lasers whose sizing succeeds and whose line at the
// laser's height has a finite positive width, the one that ranks first by the ranking's own order
// (ranks_before on the closed-form figures: noise within pz first, then the objective; above pz
// the least noise), ties to the least sigma_z, then to the catalogue's order. first_axis: each
// laser with the first axis that works, not the best (the speed-accuracy front's shortcut).
// Empty when no laser and axis size the pair; then *failed (if given) is the failure with the
// least miss (of one laser, its last axis' failure, as the sizing reports it).
// The laser chosen again at a refined, verified design (DESIGN.md "Choosing the laser"): NLopt
// moves the standoff, tilt and so the aperture, which can reverse the closed form's choice. Each
// other candidate laser whose Bayer channel gives the same line pitch (so the verified ps_z and the
// tilt sized for it hold) is put on the design: its own sizing's height, line width and exposure
// (design_at at the design's standoff, tilt and rows; the frame rate the best this laser allows
// there: best_frame_rate for a refined design, as NLopt takes it, else finalize_design's, the closed
// form's), its stripe figures at the verified ps_z, the closed-form cycle time
// L/v + 2v/a and its price; the laser returned is the one the builder's order (as choose_laser's)
// puts before the design's own, the best of them; empty when none does. The returned design is
// the old geometry with the new laser, a trigger and not a result: the caller tunes the pair again
// with the laser's own sizing (retune_for_laser) and keeps that only if it is feasible and still
// comes before the design it would replace.
struct Rechoice {
  const catalog::Laser* laser = nullptr;
  Pair pair;      // with_laser(pair, laser)
  Design design;  // the refined design's standoff, tilt and rows with this laser (not tuned for it)
  Sizing sizing;  // the pair's closed-form sizing with this laser (size_pair): the re-tune's start
};
std::optional<Rechoice> rechoose_laser(const Candidate& c, const catalog::Laser* current, const catalog::Axis* axis,
                                       const std::vector<const catalog::Laser*>& lasers, const PartInfo& part,
                                       const DesignRequest& request, bool refined = true);

// The pair tuned again for a re-chosen laser (DESIGN.md "Choosing the laser"): refine_pair with
// that laser's own sizing (r.sizing: its height, line width, exposure), warm-started at the design
// tuned for the old laser (its standoff, tilt, rows and side): with the evaluator's request's refine,
// NLopt's restart round from there, else that geometry at the new laser's closed-form frame rate; then the
// full-fidelity verification and its repairs. The result carries its stripe figures (at its
// verified ps_z) and its price with this laser; feasible or not, the caller decides whether it
// replaces the tuned design.
Candidate retune_for_laser(const Rechoice& r, const Design& tuned, const catalog::Axis* axis,
                           const Evaluator& evaluator);

std::optional<Sized> choose_laser(const Pair& pair, const std::vector<const catalog::Laser*>& lasers,
                                  const std::vector<const catalog::Axis*>& axes, const PartInfo& part,
                                  const DesignRequest& request, Sizing* failed = nullptr, bool first_axis = false);

}  // namespace lts::optimize
