// Simulation-backed steps of the design search: evaluation, constraints, NLopt refinement,
// verification. See detail.hpp.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <tuple>

#include <fmt/format.h>
#include <nlopt.hpp>

#include "detail.hpp"
#include "lts/calc/optics.hpp"
#include "lts/sim/memory.hpp"
#include "lts/sim/requirements.hpp"

namespace lts::optimize {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kBig = 1e9;  // stands in for a metric with no points, in constraint values

double pitch_mm(const Pair& p) { return p.camera->pixel_um * 1e-3; }
// The line's sampling pitch along u and v: a colour camera's Bayer channel (Pair::line_pitch_*).
double pitch_u_mm(const Pair& p) { return pitch_mm(p) * p.line_pitch_u_px; }
double pitch_v_mm(const Pair& p) { return pitch_mm(p) * p.line_pitch_v_px; }
// The height step of one v step in pixels: 1, or a 3D camera's peak-mode step (DESIGN.md
// "Catalogue conventions"), as size_pair and the simulator's ps_z use it: ps_z = PS_V v_step / sin(tilt).
double v_step_px(const Pair& p) { return p.camera->v_step_px() > 0 ? p.camera->v_step_px() : 1.0; }
// ps_x = COV_X / HRes = pitch (d - f) / f (paper eqs. 14-15, PS = COV / Res, with the focused thin
// lens' principal distance, DESIGN.md "Optics").
double ps_x_at(const Pair& p, double d_mm) { return calc::footprint_mm(pitch_u_mm(p), p.lens->f_mm, d_mm); }

bool has_housing(const DesignRequest& r) { return r.housing.size_mm.maxCoeff() > 0; }

}  // namespace

double max_frame_rate_hz(const catalog::Camera& camera, double rows) {
  rows = std::clamp(rows, 1.0, static_cast<double>(camera.vres));
  const int lo = static_cast<int>(std::floor(rows));
  const int hi = std::min(camera.vres, lo + 1);
  const double t_lo = 1.0 / camera.max_frame_rate_hz(lo);
  const double t_hi = 1.0 / camera.max_frame_rate_hz(hi);
  const double w = rows - lo;
  return 1.0 / ((1 - w) * t_lo + w * t_hi);
}

SearchBox search_box(const Pair& pair, const Sizing& sizing, const PartInfo& part,
                     const DesignRequest& request) {
  const Design& d0 = *sizing.design;
  SearchBox b;
  // Standoff: from a little inside the eq. (13) standoff (the fov margin leaves room; coverage
  // decides) and never below the lens MOD, up to where pz needs the largest tilt.
  const double d_fov = d0.standoff_mm;
  // pz sin(tilt_max) = pitch v_step (d - f) / f, so d = f (1 + pz sin(tilt_max) / (pitch v_step)).
  const double d_pz = calc::standoff_for_field_mm(request.pz_mm * std::sin(request.tilt_max_deg * kDeg),
                                                  pitch_v_mm(pair) * v_step_px(pair), pair.lens->f_mm);
  b.lo[0] = std::max({pair.lens->mod_mm, d_fov / std::sqrt(request.fov_margin), request.standoff_min_mm});
  // The box never leaves --standoff-max: the sizing keeps its standoff d <= standoff_max, so lo <=
  // standoff_max, and a box squeezed against the bound is narrow rather than beyond it.
  b.hi[0] = std::min(request.standoff_max_mm, std::max(b.lo[0] * 1.001, std::min(d_pz, 1.6 * d_fov)));
  b.lo[0] = std::min(b.lo[0], b.hi[0]);
  b.lo[1] = request.tilt_min_deg;
  b.hi[1] = request.tilt_max_deg;
  const int vres = pair.camera->vres;
  b.lo[2] = std::max(2.0, 0.4 * d0.roi_rows);
  b.hi[2] = std::min(static_cast<double>(vres), std::max(b.lo[2] + 1, 2.0 * d0.roi_rows));
  b.lo[3] = std::min(1.0, 0.5 * d0.frame_rate_hz);
  b.hi[3] = max_frame_rate_hz(*pair.camera, b.lo[2]);
  b.x0 = {std::clamp(d0.standoff_mm, b.lo[0], b.hi[0]), std::clamp(d0.tilt_deg, b.lo[1], b.hi[1]),
          std::clamp(static_cast<double>(d0.roi_rows), b.lo[2], b.hi[2]),
          std::clamp(d0.frame_rate_hz, b.lo[3], b.hi[3])};
  (void)part;
  return b;
}

double search_coverage_radius_mm(const PartInfo& part, const Design& design, const Fidelity& fidelity) {
  double spacing = 0;
  // The simulated profiles lie about length / max_frames apart with a frame stride, and py apart
  // (the design's own spacing, speed / frame rate) when the scan has no more frames than that: a
  // sparse scan (py > length / max_frames) is traced frame by frame, and a radius below py / 2
  // read the gaps between its profiles as holes the full fidelity (radius >= 1.5 py) does not see.
  if (fidelity.max_frames > 0) spacing = part.length_y_mm / fidelity.max_frames;
  if (design.frame_rate_hz > 0 && std::isfinite(design.frame_rate_hz))
    spacing = std::max(spacing, design.speed_mm_s / design.frame_rate_hz);
  if (fidelity.laser_samples > 0) {
    const double h = design.laser_height_mm + (part.working_point_mm.z() - part.target_z_min_mm);
    spacing = std::max(spacing, 2 * h * std::tan(0.5 * design.laser_fan_deg * kDeg) / fidelity.laser_samples);
  }
  return 1.5 * spacing;
}

Design design_at(const Pair& pair, const Sizing& sizing, const std::array<double, 4>& x,
                 const DesignRequest& request) {
  Design d = *sizing.design;
  d.standoff_mm = x[0];
  d.tilt_deg = x[1];
  d.roi_rows = std::clamp(static_cast<int>(std::ceil(x[2] - 1e-9)), 1, pair.camera->vres);
  d.roi_first = (pair.camera->vres - d.roi_rows) / 2;
  d.frame_rate_hz = x[3];
  d.exposure_us = exposure_at_us(*sizing.design, pair, x[0]);
  const double py = request.py_mm.value_or(ps_x_at(pair, x[0]));
  d.speed_mm_s = py * x[3];
  return d;
}

double cycle_time_at(const Pair& pair, const Sizing& sizing, const std::array<double, 4>& x,
                     const PartInfo& part, const DesignRequest& request) {
  const double py = request.py_mm.value_or(ps_x_at(pair, x[0]));
  return cycle_time_s(part.length_y_mm, py * x[3], sizing.design->accel_mm_s2);
}

Performance Evaluator::evaluate(const Design& design, const Pair& pair, const Fidelity& fidelity,
                                int* simulations) const {
  const sim::Scene scene = make_scene(design, pair, *part, *request, {});
  const auto [cams, laser, traj] = sim::scan_setup(scene, *simulator);
  sim::ScanOptions opt;
  opt.coverage = true;
  opt.clearance = has_housing(*request);
  const int frames = static_cast<int>(traj.frames.size());
  if (fidelity.max_frames > 0 && frames > fidelity.max_frames)
    opt.frame_stride = (frames + fidelity.max_frames - 1) / fidelity.max_frames;
  opt.samples_override = fidelity.laser_samples;
  opt.quantile = request->quantile;
  const bool cheap_run = opt.frame_stride > 1 || fidelity.laser_samples > 0;
  if (cheap_run) opt.coverage_radius_mm = search_coverage_radius_mm(*part, design, fidelity);
  const auto t0 = std::chrono::steady_clock::now();
  int rows_needed_out = 0;
  {
    // Memory known before the work (issue 11): a simulation that cannot fit is refused, naming
    // the pair and the estimate, before it traces.
    const sim::MemoryEstimate need = sim::estimate_scan_memory(*simulator, cams, traj, opt);
    const auto avail = sim::available_memory_bytes();
    const bool over_budget = request->max_memory_bytes > 0 && need.total() > request->max_memory_bytes;
    if (over_budget || (avail && need.to_allocate() > *avail))
      throw sim::InputError(fmt::format(
          "--pz {}: simulating {} needs {}, more than {}; ask for a coarser --py or --pz (fewer frames){}",
          request->pz_mm, pair.label(), need.text(),
          over_budget ? fmt::format("the --max-memory budget of {}",
                                    sim::format_bytes(static_cast<double>(request->max_memory_bytes)))
                      : fmt::format("the {} available (MemAvailable)", sim::format_bytes(static_cast<double>(*avail))),
          over_budget ? " or raise --max-memory" : ""));
  }
  const sim::ScanResult r = simulator->scan(cams, laser, traj, scene.housing, opt);
  if (simulations) ++*simulations;
  {
    // The ROI the target points need: ROI rows [first - 0.5, first + rows - 0.5) with
    // first = (vres - rows) / 2 must hold every row v seen on a target triangle.
    const auto& target = simulator->target_triangles();
    double vmin = std::numeric_limits<double>::infinity(), vmax = -vmin;
    for (const auto& o : r.observations) {
      if (o.triangle >= 0 && static_cast<std::size_t>(o.triangle) < target.size() && !target[o.triangle]) continue;
      vmin = std::min(vmin, o.uv.y());
      vmax = std::max(vmax, o.uv.y());
    }
    const int vres = pair.camera->vres;
    if (std::isfinite(vmin)) {
      const double vc = 0.5 * (vres - 1);
      int rows = std::clamp(static_cast<int>(std::ceil(2 * std::max(vc - vmin, vmax - vc))), 1, vres);
      auto holds = [&](int n) {
        const int first = (vres - n) / 2;
        return first - 0.5 <= vmin && first + n - 0.5 > vmax;
      };
      while (rows > 1 && holds(rows - 1)) --rows;
      while (rows < vres && !holds(rows)) ++rows;
      rows_needed_out = rows;
    }
  }
  Performance p;
  p.rows_needed = rows_needed_out;
  p.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  p.simulated = true;
  p.points = r.metrics.points;
  p.frames = r.metrics.frames;
  p.coverage = r.metrics.coverage_fraction;
  p.clearance_mm = r.metrics.min_clearance_mm;
  p.collision = r.metrics.collision;
  p.cycle_time_s = traj.cycle_time_s;
  const bool cheap = cheap_run;
  p.envelope_excess_mm = envelope_excess_mm(design, *part, *request);
  if (p.points == 0) {
    p.ps_x_mm = p.ps_y_mm = p.ps_z_mm = p.ps_surface_mm = kBig;
  } else {
    // Every statistic at the request's quantile, as lts-sim checks it (sim::check_requirements).
    p.ps_z_mm = r.metrics.ps_z_mm.at_q;
    // ps_y is the profile spacing, speed / profile rate over every frame of the trajectory: the
    // same at every fidelity. A cheap run samples the line coarsely on purpose: its ps_x says
    // nothing about the design, so the nominal value stands in (the verified run measures it);
    // its ps_surface is measured between the simulated frames, divided by the stride.
    p.ps_x_mm = cheap ? ps_x_at(pair, design.standoff_mm) : r.metrics.ps_x_mm.at_q;
    p.ps_y_mm = r.metrics.ps_y_mm.at_q;
    p.ps_surface_mm = r.metrics.ps_surface_mm.at_q;
  }
  return p;
}

double screen_violation(const Performance& p, const DesignRequest& q) {
  return std::max({p.ps_z_mm / q.pz_mm - 1.0, (q.coverage_min - p.coverage) / std::max(q.coverage_min, 1e-3),
                   p.envelope_excess_mm / 100.0,
                   p.points == 0 || p.collision ? 1.0 : -1.0});
}

std::pair<int, double> choose_side(const Design& design, const Pair& pair, const Evaluator& ev, int* simulations) {
  const std::vector<int> sides = design.cameras == 1 ? std::vector<int>{-1, +1} : std::vector<int>{design.side};
  int best_side = design.side;
  double best = std::numeric_limits<double>::infinity();
  for (int side : sides) {
    Design trial = design;
    trial.side = side;
    Performance p;
    try {
      p = ev.evaluate(trial, pair, ev.request->search, simulations);
    } catch (const std::exception&) {
      continue;
    }
    const double worst = screen_violation(p, *ev.request);
    if (worst < best) {
      best = worst;
      best_side = side;
    }
  }
  return {best_side, best};
}

std::string check_constraints(const Performance& p, const Design& d, const Pair& pair,
                              const catalog::Axis* axis, const DesignRequest& request, bool all) {
  // The same checks, statistic and tolerance as lts-sim's [requirements] (sim::check_requirements,
  // DESIGN.md "Requirements: one meaning each"), plus the station's own limits.
  const DesignRequest& q = request;
  std::string out;
  auto miss = [&](const std::string& m) {
    out += (out.empty() ? "" : ", ") + m;
    return !all;
  };
  const std::string stat = q.quantile == 0.95 ? "p95" : fmt::format("q{:g}", 100 * q.quantile);
  auto res_miss = [&](const char* quantity, double value, const char* req, double limit) {
    // With no points the values are stand-ins, not data: never printed ("no points measured" says it).
    return p.points > 0 && !sim::within_max(value, limit) &&
           miss(fmt::format("{} {} {:.5g} mm > {} {:.5g} mm", quantity, stat, value, req, limit));
  };
  if (p.points == 0 && miss("no points measured")) return out;
  if (p.collision && miss("housing collides with the part")) return out;
  if (p.envelope_excess_mm > 0 &&
      miss(fmt::format("envelope: a device is {:.4g} mm outside", p.envelope_excess_mm)))
    return out;
  if (res_miss("ps_z", p.ps_z_mm, "pz", q.pz_mm)) return out;
  if (q.py_mm && res_miss("ps_y", p.ps_y_mm, "py", *q.py_mm)) return out;
  if (q.px_mm && res_miss("ps_x", p.ps_x_mm, "px", *q.px_mm)) return out;
  if (q.ps_surface_mm && res_miss("ps_surface", p.ps_surface_mm, "ps-surface", *q.ps_surface_mm)) return out;
  if (!sim::within_min(p.coverage, q.coverage_min) &&
      miss(fmt::format("coverage {:.4f} < {:.4f}", p.coverage, q.coverage_min)))
    return out;
  if (has_housing(q) && !(p.clearance_mm >= q.housing.clearance_mm * (1 - sim::kRequirementTolerance)) &&
      miss(fmt::format("clearance {:.3g} mm < {:.3g} mm", p.clearance_mm, q.housing.clearance_mm)))
    return out;
  const double fmax = pair.camera->max_frame_rate_hz(d.roi_rows);
  if (d.frame_rate_hz > fmax * (1 + 1e-9) &&
      miss(fmt::format("frame rate {:.5g} Hz > {:.5g} Hz at {} rows", d.frame_rate_hz, fmax, d.roi_rows)))
    return out;
  if (axis && d.speed_mm_s > axis->max_speed * (1 + 1e-9) &&
      miss(fmt::format("speed {:.4g} mm/s > axis {:.4g} mm/s", d.speed_mm_s, axis->max_speed)))
    return out;
  // The motion blur limit of the light budget (DESIGN.md "Light budget"): speed * exposure <= py / 2.
  if (d.exposure_us > 0 && d.frame_rate_hz > 0) {
    const double blur = calc::motion_blur_mm(d.speed_mm_s, d.exposure_us);
    const double py = d.speed_mm_s / d.frame_rate_hz;
    if (blur > calc::kMaxBlurOfPy * py * (1 + 1e-9) &&
        miss(fmt::format("motion blur {:.4g} mm > py / 2 = {:.4g} mm", blur, calc::kMaxBlurOfPy * py)))
      return out;
  }
  return out;
}

std::string constraint_kind(const std::string& v) {
  for (const char* k : {"no points measured", "housing collides with the part", "envelope", "ps_z", "ps_y",
                        "ps_x", "ps_surface", "coverage", "clearance", "frame rate", "speed"})
    if (v.rfind(k, 0) == 0) return k;
  return v.substr(0, v.find(' '));
}

double envelope_excess_mm(const Design& design, const PartInfo& part, const DesignRequest& q) {
  if (!(q.envelope_mm.minCoeff() > 0)) return -std::numeric_limits<double>::infinity();
  const Eigen::Vector3d wp = part.working_point_mm;
  const Eigen::Vector3d lo(wp.x() - 0.5 * q.envelope_mm.x(), wp.y() - 0.5 * q.envelope_mm.y(), 0.0);
  const Eigen::Vector3d hi(wp.x() + 0.5 * q.envelope_mm.x(), wp.y() + 0.5 * q.envelope_mm.y(), q.envelope_mm.z());
  const Eigen::Vector3d half = 0.5 * q.housing.size_mm.cwiseMax(0.0);
  double worst = -std::numeric_limits<double>::infinity();
  auto device = [&](const Eigen::Vector3d& c) {
    worst = std::max({worst, (lo - (c - half)).maxCoeff(), ((c + half) - hi).maxCoeff()});
  };
  device(wp + Eigen::Vector3d(0, 0, design.laser_height_mm));
  for (int k = 0; k < design.cameras; ++k) {
    const int side = design.cameras == 1 ? design.side : (k == 0 ? -1 : +1);
    device(sim::camera_pose_from_standoff(design.standoff_mm, design.tilt_deg, side, wp).inverse().translation());
  }
  return worst;
}

// The frame rate that minimises the cycle time for a geometry: cycle = L/v + 2v/a with
// v = py * f falls with f up to v* = sqrt(L a / 2), so f is the smallest of the camera's limit at
// the rows, the axis's speed limit / py and v* / py. Every other frame rate is slower, so the
// frame-rate and speed constraints are met exactly, not searched for.
double best_frame_rate(const Pair& pair, const Sizing& sizing, const std::array<double, 4>& x,
                       const catalog::Axis* axis, const PartInfo& part, const DesignRequest& q) {
  const double py = q.py_mm.value_or(ps_x_at(pair, x[0]));
  double f = frame_rate_cap_hz(max_frame_rate_hz(*pair.camera, x[2]), exposure_at_us(*sizing.design, pair, x[0]));
  if (axis) f = std::min(f, axis->max_speed / py);
  const double a = sizing.design->accel_mm_s2;
  if (a > 0) f = std::min(f, std::sqrt(part.length_y_mm * a / 2) / py);
  return f;
}

namespace {

// Rows added to what a cheap scan's target points need: the full fidelity samples the line and
// the motion more finely and can see a target point a little further out on the sensor.
constexpr double kRowsPad = 0.01;
constexpr int kRowsPadMin = 2;
constexpr double kPsZMargin = 0.004;

// The NLopt problem of one pair over u = [standoff, tilt], scaled to [0, 1] so COBYLA's simplex
// is balanced. Each point is simulated over the whole sensor (cheap fidelity); the ROI rows are
// what its target points need (Performance::rows_needed, padded, at least the box's lowest) and
// the frame rate the best at those rows, so the cycle time is a smooth function of the geometry
// and rows are no search variable (design.hpp).
struct Problem {
  const Pair* pair = nullptr;
  const Sizing* sizing = nullptr;
  const catalog::Axis* axis = nullptr;
  const Evaluator* ev = nullptr;
  SearchBox box;
  std::map<std::pair<long long, long long>, Performance> memo;  // on (standoff, tilt)
  int simulations = 0;
  int evals = 0;
  double seconds = 0;
  std::array<double, 2> last_u{};
  bool have_last = false;
  std::array<double, 8> g{};  // constraint values at last_u (<= 0 feasible)
  double f = 0;
  std::optional<std::array<double, 4>> best_x;
  double best_f = std::numeric_limits<double>::infinity();
  Performance best_p;
  std::vector<std::pair<int, double>> trace;  // (simulations, best_f) at each improvement
  // Stall: evaluations since the best feasible cycle time last fell by kStallTol; a round stops
  // (nlopt::forced_stop) after kStallEvals. The objective is stepped (integer rows), so a local
  // method's last steps at a converged point only spend simulations.
  static constexpr double kStallTol = 3e-3;
  static constexpr int kStallEvals = 5;
  int since_improve = 0;
  bool stall_stop = true;  // local methods only: a global one's exploration is not a stall
  bool stalled() const { return stall_stop && best_x && since_improve >= kStallEvals; }
  // The least-violating point when none is feasible (largest scaled constraint value).
  std::array<double, 4> near_x{};
  double near_v = std::numeric_limits<double>::infinity();
  Performance near_p;

  // The second variable is t = sin(tilt) / sin(tilt_pz(standoff)), where tilt_pz is the tilt at
  // which the triangulation model (DESIGN.md: ps_z = PS_V / sin(tilt), PS_V = pitch (d - f) / f) gives
  // ps_z = pz exactly: the simulated ps_z is then about pz / t at every standoff, so the ps_z
  // constraint is nearly the bound t >= 1 (perspective moves it a little) instead of a curve
  // across the (standoff, tilt) box, and the rows a geometry needs (~ height sin(tilt) / PS_V =
  // height t / pz) grow with t. t spans [kTLo, kTHi]: below, ps_z fails by > 15%; above, the ROI
  // is > 35% taller (slower) than at t = 1. The tilt is clamped to the box.
  static constexpr double kTLo = 0.85, kTHi = 1.35;
  double sin_tilt_pz(double d_mm) const {
    // With a 3D camera's sub-pixel step (v_step < 1) the tilt for pz is that much smaller: without
    // it a Ranger3's t-range mapped to 63-75 deg, where its 832 rows hold ~1% of the engine's
    // height range, and NLopt never left that corner (issue 13).
    return calc::footprint_mm(pitch_v_mm(*pair) * v_step_px(*pair), pair->lens->f_mm, d_mm) / ev->request->pz_mm;
  }
  double tilt_of(double d_mm, double t) const {
    const double s = std::clamp(t * sin_tilt_pz(d_mm), std::sin(box.lo[1] * kDeg), std::sin(box.hi[1] * kDeg));
    return std::asin(s) / kDeg;
  }
  std::array<double, 2> u_of(const std::array<double, 4>& x) const {
    const double t = std::sin(x[1] * kDeg) / sin_tilt_pz(x[0]);
    return {std::clamp((x[0] - box.lo[0]) / std::max(1e-12, box.hi[0] - box.lo[0]), 0.0, 1.0),
            std::clamp((t - kTLo) / (kTHi - kTLo), 0.0, 1.0)};
  }
  int rows_for(const Performance& p) const {
    const int vres = pair->camera->vres;
    if (p.rows_needed <= 0) return vres;
    const int rows = static_cast<int>(std::ceil(p.rows_needed * (1 + kRowsPad))) + kRowsPadMin;
    return std::clamp(std::max(rows, static_cast<int>(std::ceil(box.lo[2]))), 1, vres);
  }

  void eval(const double* u) {
    const std::array<double, 2> uu{u[0], u[1]};
    if (have_last && uu == last_u) return;
    last_u = uu;
    have_last = true;
    ++evals;
    const DesignRequest& q = *ev->request;
    std::array<double, 4> x{};
    x[0] = box.lo[0] + std::clamp(u[0], 0.0, 1.0) * (box.hi[0] - box.lo[0]);
    x[1] = tilt_of(x[0], kTLo + std::clamp(u[1], 0.0, 1.0) * (kTHi - kTLo));
    const auto key = std::make_pair(std::llround(x[0] * 1e3), std::llround(x[1] * 1e4));
    auto it = memo.find(key);
    if (it == memo.end()) {
      // The whole sensor: the scan shows which rows the geometry's target points fall on.
      std::array<double, 4> xs = x;
      xs[2] = pair->camera->vres;
      xs[3] = best_frame_rate(*pair, *sizing, xs, axis, *ev->part, q);
      Design d = design_at(*pair, *sizing, xs, q);
      d.roi_first = 0;
      d.roi_rows = pair->camera->vres;
      Performance p;
      try {
        p = ev->evaluate(d, *pair, q.search, &simulations);
      } catch (const std::exception&) {
        p.points = 0;  // a design the simulator rejects counts as measuring nothing
        p.ps_z_mm = p.ps_x_mm = p.ps_y_mm = kBig;
      }
      seconds += p.seconds;
      it = memo.emplace(key, p).first;
    }
    const Performance& p = it->second;
    x[2] = rows_for(p);
    x[3] = best_frame_rate(*pair, *sizing, x, axis, *ev->part, q);
    const Design d = design_at(*pair, *sizing, x, q);
    f = cycle_time_at(*pair, *sizing, x, *ev->part, q);
    // Constraints, each scaled to order 1 (<= 0 holds).
    // ps_z aims kPsZMargin below pz: the cheap run's p95 (fewer samples, whole sensor) reads a
    // little below the verified one, and a repair after verification costs a full simulation and
    // more (verify's ps_z step).
    g[0] = std::min(p.ps_z_mm, 10 * q.pz_mm) / (q.pz_mm * (1 - kPsZMargin)) - 1.0;
    g[1] = (q.coverage_min - p.coverage) / std::max(q.coverage_min, 1e-3);
    g[2] = has_housing(q) ? (q.housing.clearance_mm - std::min(p.clearance_mm, 1e3)) /
                                std::max(q.housing.clearance_mm, 1.0)
                          : -1.0;
    g[3] = x[3] / frame_rate_cap_hz(max_frame_rate_hz(*pair->camera, x[2]), d.exposure_us) - 1.0;
    g[4] = axis ? d.speed_mm_s / axis->max_speed - 1.0 : -1.0;
    g[5] = q.px_mm ? ps_x_at(*pair, x[0]) / *q.px_mm - 1.0 : -1.0;
    g[6] = p.collision || p.points == 0 ? 1.0 : -1.0;
    // The envelope, per 100 mm outside (its excess falls with the standoff and tilt).
    g[7] = std::max(-1.0, envelope_excess_mm(d, *ev->part, q) / 100.0);
    const double worst = *std::max_element(g.begin(), g.end());
    if (worst <= 0 && f < best_f * (1 - kStallTol)) since_improve = 0;
    else if (best_x) ++since_improve;
    if (worst <= 0 && f < best_f) {
      best_f = f;
      best_x = x;
      best_p = p;
      trace.emplace_back(simulations, f);
    }
    if (worst < near_v) {
      near_v = worst;
      near_x = x;
      near_p = p;
    }
  }
};

double objective_thunk(unsigned, const double* u, double*, void* data) {
  auto* pb = static_cast<Problem*>(data);
  if (pb->stalled()) throw nlopt::forced_stop();
  pb->eval(u);
  return pb->f;
}

struct ConstraintData {
  Problem* pb;
  int index;
};
double constraint_thunk(unsigned, const double* u, double*, void* data) {
  auto* cd = static_cast<ConstraintData*>(data);
  if (cd->pb->stalled()) throw nlopt::forced_stop();
  cd->pb->eval(u);
  return cd->pb->g[cd->index];
}

}  // namespace

Design finalize_design(Design d, const Pair& pair, const catalog::Axis* axis, const DesignRequest& q) {
  d.roi_rows = std::clamp(d.roi_rows, 1, pair.camera->vres);
  d.roi_first = (pair.camera->vres - d.roi_rows) / 2;
  const double py = q.py_mm.value_or(ps_x_at(pair, d.standoff_mm));
  d.frame_rate_hz = std::min(d.frame_rate_hz, frame_rate_cap_hz(pair.camera->max_frame_rate_hz(d.roi_rows), d.exposure_us));
  d.speed_mm_s = py * d.frame_rate_hz;
  if (axis && d.speed_mm_s > axis->max_speed) {
    d.speed_mm_s = axis->max_speed;
    d.frame_rate_hz = d.speed_mm_s / py;
  }
  return d;
}

namespace {

// The NLopt optimizer of q.algorithm over the unit box [0, 1]^n.
nlopt::opt make_optimizer(const DesignRequest& q, unsigned n) {
  auto sub = [&](nlopt::algorithm a) {
    nlopt::opt o(nlopt::AUGLAG, n);
    nlopt::opt local(a, n);
    local.set_xtol_rel(1e-2);
    local.set_maxeval(q.max_evals);
    o.set_local_optimizer(local);
    return o;
  };
  if (q.algorithm == "cobyla") return nlopt::opt(nlopt::LN_COBYLA, n);
  if (q.algorithm == "bobyqa") return sub(nlopt::LN_BOBYQA);
  if (q.algorithm == "direct-l") return sub(nlopt::GN_DIRECT_L);
  if (q.algorithm == "isres") return nlopt::opt(nlopt::GN_ISRES, n);
  throw RequestError(fmt::format("--nlopt: must be cobyla, bobyqa, direct-l or isres (got \"{}\")", q.algorithm));
}

}  // namespace

Candidate refine_pair(const Pair& pair, const Sizing& sizing, const catalog::Axis* axis,
                      const Evaluator& evaluator, const Design* warm) {
  const DesignRequest& q = *evaluator.request;
  Candidate c;
  c.pair = pair;
  c.estimate = sizing.estimate;
  Design start = *sizing.design;
  std::array<double, 4> x_warm{};
  if (warm) {
    // The warm start's geometry with this sizing's laser: its height, line width and exposure
    // (design_at); its frame rate NLopt's at each point (best_frame_rate), or without refinement
    // the closed form's (finalize_design: the camera's at the rows, the blur limit, the axis).
    x_warm = {warm->standoff_mm, warm->tilt_deg, static_cast<double>(warm->roi_rows),
              std::numeric_limits<double>::infinity()};
    start = design_at(pair, sizing, x_warm, q);
    start.side = warm->side;
  }
  if (q.refine) {
    Problem pb;
    pb.pair = &pair;
    pb.sizing = &sizing;
    pb.axis = axis;
    pb.ev = &evaluator;
    pb.box = search_box(pair, sizing, *evaluator.part, q);
    pb.stall_stop = q.algorithm == "cobyla" || q.algorithm == "bobyqa";
    nlopt::srand(q.seed);
    nlopt::opt opt = make_optimizer(q, 2);
    opt.set_lower_bounds(std::vector<double>(2, 0.0));
    opt.set_upper_bounds(std::vector<double>(2, 1.0));
    opt.set_min_objective(objective_thunk, &pb);
    std::vector<ConstraintData> cds;
    cds.reserve(8);
    for (int i = 0; i < 8; ++i) cds.push_back({&pb, i});
    for (auto& cd : cds) opt.add_inequality_constraint(constraint_thunk, &cd, 1e-4);
    opt.set_xtol_rel(1e-2);
    // COBYLA's trust region only shrinks: a first step of a quarter of the standoff range lets it
    // cross the range in a few steps (the cycle often falls monotonically with the standoff).
    opt.set_initial_step(std::vector<double>{0.25, 0.05});
    const std::array<double, 2> u0 = pb.u_of(warm ? x_warm : pb.box.x0);
    std::vector<double> u(u0.begin(), u0.end());
    double fmin = 0;
    try {
      // Two rounds: COBYLA's linear models go stale on the simulated (noisy, stepped) constraints,
      // so the second round restarts from the best point with a fresh, smaller simplex.
      // A round that stalls (Problem::stalled) ends with nlopt::forced_stop: "stalled".
      auto round = [&]() {
        try {
          return opt.optimize(u, fmin);
        } catch (const nlopt::forced_stop&) {
          return nlopt::FORCED_STOP;
        }
      };
      // A warm start (a design tuned for another laser) is already the first round's result: only
      // the second round, from there.
      nlopt::result res = nlopt::FAILURE;
      if (!warm) {
        opt.set_maxeval(std::max(4, q.max_evals / 2));
        res = round();
      }
      if (warm || ((pb.best_x || std::isfinite(pb.near_v)) && pb.evals < q.max_evals)) {
        const std::array<double, 2> ub = warm ? u0 : pb.u_of(pb.best_x ? *pb.best_x : pb.near_x);
        u.assign(ub.begin(), ub.end());
        pb.since_improve = 0;
        pb.have_last = false;
        opt.set_maxeval(std::max(4, q.max_evals - pb.evals));
        opt.set_initial_step(std::vector<double>{0.08, 0.02});
        res = round();
      }
      c.nlopt_result = fmt::format("{}", static_cast<int>(res));
      switch (res) {
        case nlopt::MAXEVAL_REACHED: c.nlopt_result = "maxeval"; break;
        case nlopt::XTOL_REACHED: c.nlopt_result = "xtol"; break;
        case nlopt::FTOL_REACHED: c.nlopt_result = "ftol"; break;
        case nlopt::SUCCESS: c.nlopt_result = "success"; break;
        case nlopt::FORCED_STOP: c.nlopt_result = "stalled"; break;
        default: break;
      }
    } catch (const nlopt::roundoff_limited&) {
      c.nlopt_result = "roundoff-limited";  // the best point seen is still usable
    } catch (const std::exception& e) {
      c.nlopt_result = std::string("failed: ") + e.what();
    }
    c.simulations += pb.simulations;
    c.search_seconds = pb.seconds;
    c.nlopt_evals = pb.evals;
    c.search_trace = pb.trace;
    if (pb.best_x) {
      start = design_at(pair, sizing, *pb.best_x, q);
      c.searched = pb.best_p;
    } else if (std::isfinite(pb.near_v)) {
      start = design_at(pair, sizing, pb.near_x, q);
      c.searched = pb.near_p;
      if (pb.near_v > 0.02) {
        // Clearly infeasible at the search fidelity: no full-fidelity run.
        c.design = finalize_design(start, pair, axis, q);
        c.violation = check_constraints(pb.near_p, c.design, pair, axis, q) + " (search)";
        c.feasible = false;
        return c;
      }
    }
  }
  // Verify at full fidelity; repair what the cheap fidelity missed (twice at most).
  Design d = finalize_design(start, pair, axis, q);
  for (int attempt = 0; attempt < 3; ++attempt) {
    Performance p = evaluator.evaluate(d, pair, q.verify, &c.simulations);
    c.verify_seconds += p.seconds;
    c.design = d;
    c.verified = p;
    c.violation = check_constraints(p, d, pair, axis, q);
    if (c.violation.empty() || attempt == 2) break;
    if (c.violation.rfind("ps_z", 0) == 0 && p.points > 0 && p.ps_z_mm < 1.1 * q.pz_mm) {
      // ps_z ~ 1 / sin(beta): raise the tilt by the missing ratio (and the rows with sin beta).
      const double s0 = std::sin(d.tilt_deg * kDeg);
      const double s1 = std::min(std::sin(q.tilt_max_deg * kDeg), s0 * p.ps_z_mm / q.pz_mm * 1.01);
      if (s1 <= s0 * 1.0001) break;
      d.tilt_deg = std::asin(s1) / kDeg;
      d.roi_rows = static_cast<int>(std::ceil(d.roi_rows * s1 / s0));
      d.frame_rate_hz = std::numeric_limits<double>::infinity();
    } else if (c.violation.rfind("coverage", 0) == 0 && d.roi_rows < pair.camera->vres &&
               p.coverage > q.coverage_min - 0.02) {
      // A searched design's rows are what its target points needed (rows_needed): a small step;
      // a closed-form one's are an estimate: a large one.
      d.roi_rows = q.refine ? static_cast<int>(std::ceil(d.roi_rows * 1.04)) + 4
                            : static_cast<int>(std::ceil(d.roi_rows * 1.25)) + 8;
      d.frame_rate_hz = std::numeric_limits<double>::infinity();
    } else {
      break;
    }
    d = finalize_design(d, pair, axis, q);
  }
  c.feasible = c.violation.empty();
  return c;
}

}  // namespace lts::optimize
