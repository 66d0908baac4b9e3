// The laser of each design (DESIGN.md "Choosing the laser"), and the ranking's order that the
// choice shares with optimize::ranks_before. See detail.hpp.
#include <array>
#include <cmath>
#include <limits>

#include "detail.hpp"
#include "lts/sim/requirements.hpp"

namespace lts::optimize {

Pair with_laser(Pair pair, const catalog::Laser* laser) {
  const calc::LinePitch lp = calc::line_pitch(pair.camera->colour != catalog::Colour::mono,
                                              laser ? laser->wavelength_nm : calc::kDefaultLaserWavelengthNm);
  pair.line_pitch_u_px = lp.u_px;
  pair.line_pitch_v_px = lp.v_px;
  return pair;
}

std::optional<double> price_of(const Pair& p, int cameras, const catalog::Laser* laser, const catalog::Axis* axis) {
  if (!p.camera->price_eur || !p.lens->price_eur) return std::nullopt;
  double eur = cameras * (*p.camera->price_eur + *p.lens->price_eur);
  if (laser && laser->price_eur) eur += *laser->price_eur;
  if (axis && axis->price_eur) eur += *axis->price_eur;
  return eur;
}

bool objective_before(Objective o, double t1, std::optional<double> p1, double t2, std::optional<double> p2) {
  if (o == Objective::price) {
    const double a = p1.value_or(std::numeric_limits<double>::infinity());
    const double b = p2.value_or(std::numeric_limits<double>::infinity());
    if (a != b) return a < b;
  }
  return t1 < t2;
}

bool ranks_before(const RankFigures& a, const RankFigures& b, const DesignRequest& q) {
  const bool na = !sim::within_max(a.sigma_z_mm, q.pz_mm), nb = !sim::within_max(b.sigma_z_mm, q.pz_mm);
  if (na != nb) return nb;
  if (na && a.sigma_z_mm != b.sigma_z_mm) return a.sigma_z_mm < b.sigma_z_mm;
  return objective_before(q.objective, a.cycle_time_s, a.price_eur, b.cycle_time_s, b.price_eur);
}

// The builder's order of one pair's lasers: the ranking's, ties (equal objective within pz) to the
// least sigma_z. The ranking's order and not the objective first everywhere: above pz the ranking
// orders by sigma_z, so a laser chosen there by the objective could only rank its pair lower than
// the quietest laser would.
bool laser_before(const RankFigures& fa, const RankFigures& fb, const DesignRequest& q) {
  if (ranks_before(fa, fb, q)) return true;
  if (ranks_before(fb, fa, q)) return false;
  return fa.sigma_z_mm < fb.sigma_z_mm;
}

namespace {

bool laser_before(const Sized& a, const Sized& b, const DesignRequest& q) {
  return laser_before(a.figures(), b.figures(), q);
}

}  // namespace

std::optional<Sized> choose_laser(const Pair& pair, const std::vector<const catalog::Laser*>& lasers,
                                  const std::vector<const catalog::Axis*>& axes, const PartInfo& part,
                                  const DesignRequest& q, Sizing* failed, bool first_axis) {
  // Re-sized per laser rather than sized once and the laser swapped afterwards: the laser's fan and
  // focus distance set its height above the part (size_pair), its power the exposure and so the
  // frame rate, and its wavelength a colour camera's Bayer channel (the line pitch the tilt is sized
  // with). The closed form costs microseconds a laser (docs/BENCHMARKS.md), so the exact geometry of
  // each candidate is cheaper than the restriction "only lasers whose fan is at least the one sized
  // with" would be in lost choices (a narrow fan raised to its focus distance covers the part too).
  std::optional<Sized> best;
  bool have_failure = false;
  for (const catalog::Laser* laser : lasers) {
    const Pair p = with_laser(pair, laser);
    std::optional<Sized> own;  // this laser with its best axis
    Sizing last;
    for (const catalog::Axis* a : axes) {
      Sizing s = size_pair(p, laser, a, part, q);
      if (!s.design) {
        last = std::move(s);
        continue;
      }
      const std::optional<double> price = price_of(p, s.design->cameras, laser, a);
      if (!own || objective_before(q.objective, s.estimate.cycle_time_s, price, own->sizing.estimate.cycle_time_s,
                                   own->price))
        own = Sized{p, std::move(s), laser, a, price, {}};
      if (first_axis) break;
    }
    if (!own) {
      // One laser: its last axis' failure, as before lasers were chosen; several: the least miss.
      if (failed && (!have_failure || (last.miss > 0 && (!(failed->miss > 0) || last.miss < failed->miss)))) {
        *failed = last;
        have_failure = true;
      }
      continue;
    }
    // The line at the laser's height must be a width the stripe model can use (the catalogue
    // loader already refuses a non-positive width; a defence, not a filter that acts today).
    const double w_mm = own->sizing.design->line_width_mm;
    if (laser && !(std::isfinite(w_mm) && w_mm > 0)) continue;
    own->stripe = stripe_figures(own->pair, *own->sizing.design, laser, own->sizing.estimate.ps_z_mm, q, part);
    if (!best || laser_before(*own, *best, q)) best = std::move(own);
  }
  if (!best && failed && !have_failure) {
    *failed = Sizing{};
    failed->reason = "no laser's line has a valid width at its height";
    failed->detail = failed->reason;
  }
  return best;
}

std::optional<Rechoice> rechoose_laser(const Candidate& c, const catalog::Laser* current, const catalog::Axis* axis,
                                       const std::vector<const catalog::Laser*>& lasers, const PartInfo& part,
                                       const DesignRequest& q, bool refined) {
  if (!c.verified || lasers.size() < 2) return std::nullopt;
  const double ps_z = c.verified->ps_z_mm;
  // The design's own laser, its figures in the same closed form as the others'.
  RankFigures best{c.stripe.sigma_z_mm, cycle_time_s(part.length_y_mm, c.design.speed_mm_s, c.design.accel_mm_s2),
                   c.price_eur};
  std::optional<Rechoice> out;
  for (const catalog::Laser* laser : lasers) {
    if (laser == current || !laser) continue;
    const Pair p = with_laser(c.pair, laser);
    if (p.line_pitch_u_px != c.pair.line_pitch_u_px || p.line_pitch_v_px != c.pair.line_pitch_v_px) continue;
    const Sizing s = size_pair(p, laser, axis, part, q);
    if (!s.design) continue;
    std::array<double, 4> x{c.design.standoff_mm, c.design.tilt_deg, static_cast<double>(c.design.roi_rows),
                            c.design.frame_rate_hz};
    // This laser's exposure sets its own blur limit (motion blur <= py / 2): the frame rate is the
    // best this laser allows at the design's rows, lower or higher than the old laser's, by the rule
    // the design was tuned with (NLopt's best_frame_rate, or the closed form's), as the re-tune
    // starts from it (retune_for_laser).
    x[3] = refined ? best_frame_rate(p, s, x, axis, part, q) : std::numeric_limits<double>::infinity();
    Design d = design_at(p, s, x, q);
    if (!refined) d = finalize_design(d, p, axis, q);
    d.side = c.design.side;
    d.roi_first = c.design.roi_first;
    const double w_mm = d.line_width_mm;
    if (!(std::isfinite(w_mm) && w_mm > 0)) continue;
    const calc::WorkingPointNoise stripe = stripe_figures(p, d, laser, ps_z, q, part);
    const RankFigures f{stripe.sigma_z_mm, cycle_time_s(part.length_y_mm, d.speed_mm_s, d.accel_mm_s2),
                        price_of(p, d.cameras, laser, axis)};
    if (laser_before(f, best, q)) {
      best = f;
      out = Rechoice{laser, p, d, s};
    }
  }
  return out;
}

Candidate retune_for_laser(const Rechoice& r, const Design& tuned, const catalog::Axis* axis,
                           const Evaluator& evaluator) {
  Sizing s = r.sizing;
  s.design->side = tuned.side;  // the side the screen chose (the laser hangs in the plane between the sides)
  Candidate c = refine_pair(r.pair, s, axis, evaluator, &tuned);
  const DesignRequest& q = *evaluator.request;
  c.price_eur = price_of(c.pair, c.design.cameras, r.laser, axis);
  c.stripe = stripe_figures(c.pair, c.design, r.laser, c.verified ? c.verified->ps_z_mm : c.estimate.ps_z_mm, q,
                            *evaluator.part);
  return c;
}

}  // namespace lts::optimize
