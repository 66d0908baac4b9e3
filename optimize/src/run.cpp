// The whole lts-design job, run_design, as a pipeline of named stages. See design.hpp.
//
//   check      DesignRequest::check(devices): the request's values and IDs (request.cpp)
//   devices    resolve_devices: the laser candidates and the axes (request.cpp)
//   enumerate  enumerate_pairs: camera x lens pairs that fit (sizing.cpp)
//   build      the part on the table, its BVH and coverage target (one Simulator for every scan)
//   size       choose_laser per pair: size_pair per laser and axis, the pair's laser and its best
//              axis kept (laser.cpp); estimate order, per-camera first
//   screen     one cheap simulation per promising pair, both sides of the laser (choose_side)
//   refine     NLopt on the pairs the screen passed, each verified at full fidelity (refine_pair);
//              a laser chosen again at a verified design: the pair tuned again for it
//              (rechoose_laser, retune_for_laser; in Job::account, also for fill's designs)
//   fill       closed-form designs verified until --top are feasible
//   rank       objective order, per-camera and --top limits
//   front      the speed-accuracy front (estimates at a ladder of pz, and the verified designs)
//   explain    with nothing feasible: the binding constraint and the nearest candidate, one line
//
// The stages share one Job (the request, the devices, the built simulator, the report); each
// reads what the one before left in it.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>

#include <fmt/format.h>

#include "detail.hpp"
#include "lts/sim/requirements.hpp"

namespace lts::optimize {
namespace {

std::string fmt_mm(double v) { return fmt::format("{:.4g}", v); }

double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

double cycle(const Candidate& c) { return c.verified ? c.verified->cycle_time_s : c.estimate.cycle_time_s; }

// What the stages share.
struct Job {
  Job(const DesignRequest& request, const Devices& d, const Enumeration& e, const sim::Simulator& s, DesignReport& r,
      std::function<void(double, const std::string&)> p)
      : q(request), devices(d), en(e), simulator(s), report(r), progress(std::move(p)) {}
  const DesignRequest& q;
  const Devices& devices;
  const Enumeration& en;
  const sim::Simulator& simulator;
  DesignReport& report;
  std::function<void(double, const std::string&)> progress;
  // size
  std::vector<Sized> sized;
  std::vector<Sizing> dropped_sizings;  // pairs the closed form drops, with the pair of each
  std::vector<const Pair*> dropped_pairs;
  const Sizing* nearest = nullptr;      // of dropped_sizings: the least miss
  // screen, refine, fill
  std::vector<double> screen_worst;
  std::vector<int> refine_list;
  std::vector<Candidate> feasible, infeasible;

  const PartInfo& part() const { return report.part; }
  Evaluator evaluator(const DesignRequest& request) const { return {&simulator, &report.part, &request}; }
  // At most per_camera designs per camera model are ranked.
  bool camera_full(const Pair& p) const {
    if (q.per_camera <= 0) return false;
    int n = 0;
    for (const auto& c : feasible) n += c.pair.camera == p.camera;
    return n >= q.per_camera;
  }
  int distinct_feasible() const {
    if (q.per_camera <= 0) return static_cast<int>(feasible.size());
    std::map<std::string, int> n;
    int k = 0;
    for (const auto& c : feasible) k += ++n[c.pair.camera->id] <= q.per_camera;
    return k;
  }
  void account(Candidate&& c, const Sized& sz, bool refined) {
    // The design's own laser (choose_laser) in its price and its stripe.
    const catalog::Laser* laser = sz.laser;
    c.price_eur = price_of(c.pair, c.design.cameras, laser, sz.axis);
    // The stripe's noise beside ps_z; --sigma-z drops a design whose binding sigma exceeds it.
    c.stripe = stripe_figures(c.pair, c.design, laser, c.verified ? c.verified->ps_z_mm : c.estimate.ps_z_mm, q,
                              part());
    // The laser chosen again at the refined design; with another laser the pair is tuned again for
    // it (retune_for_laser: its own sizing, NLopt warm-started at this design, the verification),
    // and that design replaces this one only if it is feasible and still comes first in the
    // builder's order (DESIGN.md "Choosing the laser").
    if (c.feasible) {
      const bool tuned = q.refine && refined;  // by NLopt, else the closed form verified
      if (const std::optional<Rechoice> r = rechoose_laser(c, laser, sz.axis, devices.lasers, part(), q, tuned)) {
        DesignRequest qi = q;
        qi.refine = tuned;
        qi.progress = nullptr;
        Candidate t = retune_for_laser(*r, c.design, sz.axis, evaluator(qi));
        const auto figures = [](const Candidate& x) {
          return RankFigures{x.stripe.sigma_z_mm, cycle(x), x.price_eur};
        };
        const bool take = t.feasible && laser_before(figures(t), figures(c), q);
        Candidate& kept = take ? t : c;
        const Candidate& other = take ? c : t;
        kept.simulations += other.simulations;
        kept.search_seconds += other.search_seconds;
        kept.verify_seconds += other.verify_seconds;
        kept.nlopt_evals += other.nlopt_evals;
        if (take) c = std::move(t);
      }
    }
    if (c.feasible && q.sigma_z_mm && !sim::within_max(c.stripe.sigma_z_mm, *q.sigma_z_mm)) {
      c.feasible = false;
      c.violation = fmt::format("sigma_z {:.4g} mm ({}) above --sigma-z {:.4g} mm", c.stripe.sigma_z_mm,
                                calc::to_string(c.stripe.speckle_sigma_z_mm.value_or(0) >= c.stripe.peak_sigma_z_mm.value_or(0)
                                                    ? calc::BindingLimit::speckle
                                                    : calc::BindingLimit::peak),
                                *q.sigma_z_mm);
    }
    report.simulations += c.simulations;
    report.search_seconds += c.search_seconds;
    report.verify_seconds += c.verify_seconds;
    if (refined) ++report.pairs_refined;
    (c.feasible ? feasible : infeasible).push_back(std::move(c));
  }
};

// build: the part centred on the table, one simulator (BVH, coverage target) for every scan.
std::unique_ptr<sim::Simulator> build(const sim::Mesh& part_cad, const DesignRequest& q, DesignReport& report) {
  const sim::Placement placement = centred_placement(part_cad, q.orient);
  auto simulator = std::make_unique<sim::Simulator>(part_cad, placement, std::vector<sim::Mesh>{}, coverage_spec(q),
                                                    q.threads);
  report.part = part_info(*simulator, placement);
  report.build_seconds = simulator->build_seconds();
  for (const auto& smp : simulator->samples()) report.target_area_mm2 += smp.area_mm2;
  report.unreachable_area_mm2 = simulator->unreachable_area_mm2();
  return simulator;
}

// size: every pair in closed form with its laser (choose_laser: each candidate laser sized, the
// one the ranking's order puts first kept) and that laser's best axis; the dropped ones counted by
// reason and the nearest of them kept; then estimate order, each camera's best per_camera pairs
// first (so the screen and refinement look at as many models as they can).
void size_all(Job& job) {
  const DesignRequest& q = job.q;
  job.dropped_sizings.reserve(job.en.pairs.size());
  for (const Pair& p : job.en.pairs) {
    Sizing last;
    if (std::optional<Sized> best = choose_laser(p, job.devices.lasers, job.devices.axes, job.part(), q, &last)) {
      job.sized.push_back(std::move(*best));
    } else {
      ++job.report.dropped[last.reason];
      job.dropped_sizings.push_back(last);
      job.dropped_pairs.push_back(&p);
    }
  }
  // The nearest of the pairs the closed form drops: the least miss of its binding constraint.
  for (const Sizing& s : job.dropped_sizings)
    if (s.miss > 0 && (!job.nearest || s.miss < job.nearest->miss)) job.nearest = &s;
  job.report.pairs_sized = static_cast<int>(job.sized.size());
  std::stable_sort(job.sized.begin(), job.sized.end(), [&](const Sized& a, const Sized& b) {
    if (objective_before(q.objective, a.sizing.estimate.cycle_time_s, a.price, b.sizing.estimate.cycle_time_s, b.price))
      return true;
    if (objective_before(q.objective, b.sizing.estimate.cycle_time_s, b.price, a.sizing.estimate.cycle_time_s, a.price))
      return false;
    return a.stripe.sigma_z_mm < b.stripe.sigma_z_mm;  // equally fast (e.g. both at the axis' speed): the quieter first
  });
  if (q.per_camera > 0) {
    std::map<std::string, int> seen;
    std::stable_partition(job.sized.begin(), job.sized.end(),
                          [&](const Sized& z) { return ++seen[z.pair.camera->id] <= q.per_camera; });
  }
}

// screen: one cheap simulation of each of the most promising closed-form designs, on both sides
// of the laser for a single camera (choose_side keeps the better). Its worst scaled constraint
// (screen_violation) orders what NLopt refines.
void screen(Job& job) {
  const DesignRequest& q = job.q;
  const int n_screen = std::min<int>(static_cast<int>(job.sized.size()), q.refine ? q.screen_pairs : 0);
  job.screen_worst.assign(job.sized.size(), std::numeric_limits<double>::infinity());
  const Evaluator ev = job.evaluator(q);
  for (int i = 0; i < n_screen; ++i) {
    job.progress(0.3 * i / std::max(1, n_screen), "screening " + job.sized[i].pair.label());
    int sims = 0;
    const auto t = std::chrono::steady_clock::now();
    Design& d = *job.sized[i].sizing.design;
    const auto [best_side, worst] = choose_side(d, job.sized[i].pair, ev, &sims);
    job.screen_worst[i] = worst;
    d.side = best_side;
    job.report.search_seconds += seconds_since(t);
    job.report.simulations += sims;
  }
}

// refine: pairs whose screen is within 5% of every constraint, in estimate order (at most
// refine_pairs); if none is, the two nearest (for the nearest-miss report). Each is refined and
// verified (refine_pair).
void refine(Job& job) {
  const DesignRequest& q = job.q;
  const int n_screen = std::min<int>(static_cast<int>(job.sized.size()), q.refine ? q.screen_pairs : 0);
  for (int i = 0; i < n_screen && static_cast<int>(job.refine_list.size()) < q.refine_pairs; ++i)
    if (job.screen_worst[i] <= 0.05) job.refine_list.push_back(i);
  if (job.refine_list.empty() && n_screen > 0) {
    std::vector<int> idx(n_screen);
    std::iota(idx.begin(), idx.end(), 0);
    std::stable_sort(idx.begin(), idx.end(),
                     [&](int a, int b) { return job.screen_worst[a] < job.screen_worst[b]; });
    for (int k = 0; k < std::min(2, n_screen); ++k) job.refine_list.push_back(idx[k]);
  }
  for (std::size_t k = 0; k < job.refine_list.size(); ++k) {
    const Sized& sz = job.sized[job.refine_list[k]];
    job.progress(0.3 + 0.6 * k / job.refine_list.size(), sz.pair.label());
    DesignRequest qi = q;
    qi.progress = nullptr;
    job.account(refine_pair(sz.pair, sz.sizing, sz.axis, job.evaluator(qi)), sz, true);
  }
}

// fill: until --top camera models are feasible, closed-form designs (verified, with repairs) of
// pairs the screen found within 2% (or, without refinement, in estimate order).
void fill(Job& job) {
  const DesignRequest& q = job.q;
  int filled = 0;
  for (int i = 0; i < static_cast<int>(job.sized.size()); ++i) {
    if (job.distinct_feasible() >= q.top) break;
    if (std::find(job.refine_list.begin(), job.refine_list.end(), i) != job.refine_list.end()) continue;
    if (q.refine && !(job.screen_worst[i] <= 0.02)) continue;
    if (job.camera_full(job.sized[i].pair)) continue;
    if (filled >= q.top) break;
    ++filled;
    job.progress(0.9, "verifying " + job.sized[i].pair.label());
    DesignRequest qi = q;
    qi.refine = false;
    qi.progress = nullptr;
    const Sized& sz = job.sized[i];
    job.account(refine_pair(sz.pair, sz.sizing, sz.axis, job.evaluator(qi)), sz, false);
  }
}

// rank: the feasible in objective order, those whose stripe noise stays within pz before those
// whose noise exceeds it, at most per_camera per camera model and --top rows; the infeasible
// counted in the dropped table by the constraint they missed.
void rank(Job& job) {
  const DesignRequest& q = job.q;
  std::vector<Candidate>& feasible = job.feasible;
  std::stable_sort(feasible.begin(), feasible.end(), [&](const Candidate& a, const Candidate& b) {
    return ranks_before(a, b, q);
  });
  for (const Candidate& c : job.infeasible)
    ++job.report.dropped[std::string(c.verified ? "verified: " : "search: ") + constraint_kind(c.violation)];
  job.report.infeasible = job.infeasible;
  if (q.per_camera > 0) {
    std::map<std::string, int> n;
    std::erase_if(feasible, [&](const Candidate& c) { return ++n[c.pair.camera->id] > q.per_camera; });
  }
  if (static_cast<int>(feasible.size()) > q.top) feasible.resize(q.top);
  job.report.ranked = feasible;
}

// front: closed-form estimates at a ladder of pz around the asked one (each sized pair, its
// first axis that works), and the verified designs.
void front(Job& job) {
  const DesignRequest& q = job.q;
  DesignReport& report = job.report;
  job.progress(0.97, "speed-accuracy front");
  for (const double k : {0.5, 0.7071, 1.0, 1.4142, 2.0, 2.8284, 4.0}) {
    DesignRequest qk = q;
    qk.pz_mm = q.pz_mm * k;
    for (const Pair& p : job.en.pairs) {
      // each pair with its laser at this pz, and the first axis that works with it (one axis per
      // pair is enough for the front's shape)
      const std::optional<Sized> s = choose_laser(p, job.devices.lasers, job.devices.axes, job.part(), qk, nullptr, true);
      if (!s) continue;
      report.pareto.push_back(
          {p.label(), qk.pz_mm, s->sizing.estimate.ps_z_mm, s->sizing.estimate.cycle_time_s, false, false});
    }
  }
  for (const Candidate& c : report.ranked)
    report.pareto.push_back({c.pair.label(), q.pz_mm, c.verified->ps_z_mm, c.verified->cycle_time_s, true, false});
  mark_pareto_front(report.pareto);
}

// explain, when the closed form dropped every pair or none was left: what binds, one line.
std::string explain_unsized(const Job& job) {
  const DesignRequest& q = job.q;
  const DesignReport& report = job.report;
  if (job.en.pairs.empty()) {
    std::string why;
    for (const auto& [reason, n] : report.filtered)
      why += fmt::format("{}{} cameras: {}", why.empty() ? "" : "; ", n, reason);
    return "no camera x lens pair fits (mount, image circle) among the devices selected" +
           (why.empty() ? std::string() : " (left out: " + why + ")");
  }
  if (job.nearest) {
    const Sizing& n = *job.nearest;
    const Pair& pair = *job.dropped_pairs[static_cast<std::size_t>(job.nearest - job.dropped_sizings.data())];
    if (n.reason == "pz finer than the pixel footprint" || n.reason == "lens minimum object distance")
      return fmt::format("no pair reaches pz {} mm; best is {} mm with {} at {:.0f} mm ({})", fmt_mm(q.pz_mm),
                         fmt_mm(n.best_ps_z_mm), pair.label(), n.best_ps_z_standoff_mm, n.detail);
    return fmt::format("no pair is feasible; nearest: {}: {}", pair.label(), n.detail);
  }
  const auto top_reason = std::max_element(report.dropped.begin(), report.dropped.end(),
                                           [](auto& a, auto& b) { return a.second < b.second; });
  return fmt::format("no pair is feasible: {} ({} pairs)", top_reason->first, top_reason->second);
}

// explain, when designs were refined and verified but each misses a constraint: the candidate
// nearest to meeting the most common one, with every constraint it misses at full fidelity;
// report.nearest is that candidate (lts-design --out writes its scene).
void explain_infeasible(Job& job) {
  const DesignRequest& q = job.q;
  DesignReport& report = job.report;
  std::map<std::string, int> kinds;
  for (const auto& c : job.infeasible) ++kinds[constraint_kind(c.violation)];
  const std::string kind =
      std::max_element(kinds.begin(), kinds.end(), [](auto& a, auto& b) { return a.second < b.second; })->first;
  auto perf = [&](const Candidate& c) -> const Performance& {
    return c.verified ? *c.verified : c.searched ? *c.searched : c.estimate;
  };
  auto miss = [&](const Candidate& c) {
    const Performance& p = perf(c);
    if (kind == "ps_z") return p.ps_z_mm / q.pz_mm;
    if (kind == "ps_surface" && q.ps_surface_mm) return p.ps_surface_mm / *q.ps_surface_mm;
    if (kind == "coverage") return q.coverage_min - p.coverage;
    if (kind == "clearance") return -p.clearance_mm;
    if (kind == "envelope") return p.envelope_excess_mm;
    return cycle(c);
  };
  const Candidate* best = nullptr;
  for (const auto& c : report.infeasible)
    if (constraint_kind(c.violation) == kind && (!best || miss(c) < miss(*best))) best = &c;
  Candidate b = *best;
  if (!b.verified) {
    // The nearest miss is reported from the full-fidelity simulation.
    const auto t = std::chrono::steady_clock::now();
    b.verified = job.evaluator(q).evaluate(b.design, b.pair, q.verify, &b.simulations);
    report.simulations += 1;
    report.verify_seconds += seconds_since(t);
  }
  const catalog::Axis* axis = nullptr;
  for (const catalog::Axis* a : job.devices.axes)
    if (a && a->id == b.design.axis_id) axis = a;
  const std::string all = check_constraints(*b.verified, b.design, b.pair, axis, q, true);
  b.violation = all.empty() ? b.violation : all;
  // A second camera helps a design that sees part of the target, not one that sees nothing: then
  // the part's size, unit or pose is the likelier cause (a 0.1 mm bearing read in the wrong unit).
  const bool nothing = b.verified->points == 0;
  const std::string hint =
      nothing ? " (nothing measured: check the part's size line, --units, --scale and --rotate-deg)"
      : all.find("coverage") == std::string::npos ? ""
      : q.rig == Rig::single ? " (try --rig dual)"
                             : " (two cameras still miss it: lower --coverage, or name the surfaces to measure with "
                               "--target, see --list-groups)";
  const Design& d = b.design;
  report.no_feasible_message =
      fmt::format("no pair meets every constraint; nearest: {} at {:.1f} mm, tilt {:.2f} deg, {}+{} rows: {}{}",
                  b.pair.label(), d.standoff_mm, d.tilt_deg, d.roi_first, d.roi_rows, b.violation, hint);
  report.nearest = b;
}

}  // namespace

DesignReport run_design(const sim::Mesh& part_cad, const catalog::Catalog& devices, const DesignRequest& q) {
  q.check();
  const auto t0 = std::chrono::steady_clock::now();
  DesignReport report;
  const Devices resolved = resolve_devices(devices, q);
  // A colour camera sees the line through the Bayer channel of the laser's wavelength: each pair
  // gets its line pitch from each candidate laser when it is sized (choose_laser, with_laser).
  const Enumeration en = enumerate_pairs(devices, q);
  report.dropped = en.dropped;
  report.filtered = en.filtered;
  report.pairs_considered = static_cast<int>(en.pairs.size());
  for (const auto& [reason, n] : en.dropped) report.pairs_considered += n;
  auto progress = [&](double f, const std::string& what) {
    if (q.progress) q.progress(std::clamp(f, 0.0, 1.0), what);
  };
  progress(0.0, "building the scene");
  const std::unique_ptr<sim::Simulator> simulator = build(part_cad, q, report);

  Job job(q, resolved, en, *simulator, report, progress);
  size_all(job);
  screen(job);
  refine(job);
  fill(job);
  rank(job);
  front(job);
  if (report.ranked.empty()) {
    if (job.sized.empty()) report.no_feasible_message = explain_unsized(job);
    else if (!job.infeasible.empty()) explain_infeasible(job);
    else report.no_feasible_message = "no sized pair was simulated (--screen-pairs 0 with refinement on)";
  }
  progress(1.0, "done");
  report.seconds = seconds_since(t0);
  return report;
}

bool noise_above_pz(const Candidate& c, const DesignRequest& q) {
  return !sim::within_max(c.stripe.sigma_z_mm, q.pz_mm);
}

bool ranks_before(const Candidate& a, const Candidate& b, const DesignRequest& q) {
  return ranks_before(RankFigures{a.stripe.sigma_z_mm, cycle(a), a.price_eur},
                      RankFigures{b.stripe.sigma_z_mm, cycle(b), b.price_eur}, q);
}

}  // namespace lts::optimize
