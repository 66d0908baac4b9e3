// The physics noise model's per-point sigma (Simulator::stripe_sigma; DESIGN.md "Stripe noise
// from physics"): speckle and the peak detector at each observation's own geometry, with the
// closed forms of calc/stripe_noise.hpp.
#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include "lts/calc/stripe_noise.hpp"
#include "point_sigma.hpp"
#include "lts/sim/noise.hpp"
#include "lts/sim/simulator.hpp"
#include "simulator_state.hpp"
#include "triangulation.hpp"

namespace lts::sim {
namespace {

// The k-th smallest value (k from 0) of v at two ranks, for floats that are all in [+0, +inf]:
// their bit patterns order as unsigned integers, so counts of the top 16 bits find each rank's
// top bits, and counts of the low 16 bits among the values with those its exact value (a radix
// select; Knuth, TAOCP vol. 3, 5.2.5). The values std::nth_element would give, in two passes
// over v (both ranks at once), without a copy of it; nullopt when v holds a NaN or a value with
// the sign bit set (-0 included), or more values than the counts hold. Two passes of 2^16 bins
// took 0.54 of the time of three of 2^11 (docs/BENCHMARKS.md 2026-12-22); the counts (3 x 256 KB)
// are the calling thread's, kept from call to call, so that only its first call pays for their
// pages.
std::optional<std::array<float, 2>> radix_select(const std::vector<float>& v, std::size_t k0, std::size_t k1) {
  if (v.size() >= (std::size_t{1} << 32)) return std::nullopt;
  using Counts = std::array<std::uint32_t, 1u << 16>;
  thread_local const std::unique_ptr<std::array<Counts, 3>> counts = std::make_unique<std::array<Counts, 3>>();
  Counts &c = (*counts)[0], &c0 = (*counts)[1], &c1 = (*counts)[2];
  // The bin of rank k in the counts h; k becomes the rank within the bin.
  auto find = [](const Counts& h, std::size_t& k) {
    std::size_t sum = 0;
    for (std::uint32_t j = 0;; ++j) {
      if (sum + h[j] > k) {
        k -= sum;
        return j;
      }
      sum += h[j];
    }
  };
  std::size_t k[2] = {k0, k1};
  c.fill(0);
  std::uint32_t bad = 0;
  for (const float x : v) {
    const auto b = std::bit_cast<std::uint32_t>(x);
    bad |= static_cast<std::uint32_t>(b > 0x7f800000u);  // a NaN or a negative value
    ++c[b >> 16];
  }
  if (bad) return std::nullopt;
  const std::uint32_t top0 = find(c, k[0]), top1 = find(c, k[1]);
  c0.fill(0);
  if (top1 != top0) c1.fill(0);
  for (const float x : v) {
    const auto b = std::bit_cast<std::uint32_t>(x);
    const std::uint32_t top = b >> 16;
    if (top == top0) ++c0[b & 0xffffu];
    else if (top == top1) ++c1[b & 0xffffu];
  }
  const std::uint32_t low0 = find(c0, k[0]), low1 = find(top1 == top0 ? c0 : c1, k[1]);
  return std::array<float, 2>{std::bit_cast<float>((top0 << 16) | low0), std::bit_cast<float>((top1 << 16) | low1)};
}

// The peak detector's sigma_v curve at a camera's noise, kept for the PointSigmas that follow
// (a Monte Carlo's scans, lts-design's simulations, the benchmark's rounds): building one reads
// peak_sigma_v_px at 16 129 widths, 0.3-0.9 ms with its Monte Carlo results cached in calc and
// 10-18 ms where they are not (shot noise below snr 100; docs/BENCHMARKS.md 2026-12-22). The
// last 16 curves (129 kB each), by detector and noise to the last bit; thread-safe.
std::shared_ptr<const calc::PeakSigmaCurve> peak_curve(calc::PeakDetector d, const calc::PeakNoise& noise) {
  struct Entry {
    calc::PeakDetector d;
    double snr, shot_fraction;
    std::shared_ptr<const calc::PeakSigmaCurve> curve;
  };
  static std::mutex mutex;
  static std::vector<Entry> kept;  // the most recently used last
  const std::lock_guard lock(mutex);
  for (auto it = kept.begin(); it != kept.end(); ++it)
    if (it->d == d && std::bit_cast<std::uint64_t>(it->snr) == std::bit_cast<std::uint64_t>(noise.snr) &&
        std::bit_cast<std::uint64_t>(it->shot_fraction) == std::bit_cast<std::uint64_t>(noise.shot_fraction)) {
      Entry e = std::move(*it);
      kept.erase(it);
      kept.push_back(std::move(e));
      return kept.back().curve;
    }
  auto curve = std::make_shared<const calc::PeakSigmaCurve>(d, noise);  // throws naming a bad input
  if (kept.size() == 16) kept.erase(kept.begin());
  kept.push_back({d, noise.snr, noise.shot_fraction, curve});
  return curve;
}

// Median and p95 (nearest rank, as the resolution quantiles) of v; at_q = p95.
Quantiles median_p95(const std::vector<float>& v) {
  Quantiles q;
  q.n = v.size();
  if (v.empty()) return q;
  const std::size_t n = v.size();
  auto rank = [&](double p) { return std::min(n - 1, static_cast<std::size_t>(std::floor(p * (n - 1) + 0.5))); };
  const std::size_t k50 = rank(0.5), k95 = rank(0.95);
  if (const auto r = radix_select(v, k50, k95)) {
    q.median = (*r)[0];
    q.p95 = (*r)[1];
  } else {  // a NaN or a negative value: by the comparisons of a copy
    std::vector<float> c = v;
    std::nth_element(c.begin(), c.begin() + static_cast<std::ptrdiff_t>(k50), c.end());
    q.median = c[k50];
    std::nth_element(c.begin() + static_cast<std::ptrdiff_t>(k50), c.begin() + static_cast<std::ptrdiff_t>(k95), c.end());
    q.p95 = c[k95];
  }
  q.at_q = q.p95;
  return q;
}

}  // namespace

// The per-call part of PointSigma (point_sigma.hpp): the closed forms of calc/stripe_noise.hpp
// (the speckle sigma_z, the line's width seen, the peak detector's sigma_v) per point, rearranged
// so that a point costs one division and two square roots and no transcendental function (a
// camera with an aperture adds its blur circle, CameraModel::blur_px, out of line) (DESIGN.md
// "Stripe noise from physics", "How a point is computed"; docs/BENCHMARKS.md 2026-12-22). What
// does not change from point to point is taken out of the loop, with the calc functions'
// argument checks done once here (a point whose own value would fail one goes through
// the calc function, which throws naming it, as before). The values agree with the calc
// functions evaluated at every point to a double's rounding, and the floats stored are the same to
// the last bit on the tests' scenes and the benchmark's plate (tests/sim/stripe_sigma_reference.hpp
// is that oracle).
detail::PointSigma::PointSigma(const std::vector<CameraModel>& cameras, const LaserModel& laser,
                               const NoiseSpec& noise, const std::vector<Eigen::Vector3d>& normals)
    : cameras_(cameras), ph_(noise.physics), normals_(normals) {
  if (noise.model != NoiseModelKind::physics)
    throw std::invalid_argument("stripe_sigma: [noise] model is not \"physics\"");
  const PhysicsNoiseSpec& ph = noise.physics;
  if (ph.cameras.size() != cameras.size())
    throw std::invalid_argument(fmt::format("stripe_sigma: the physics noise has {} cameras' parameters for {} cameras",
                                            ph.cameras.size(), cameras.size()));
  const calc::PeakDetector detector = calc::parse_peak_detector(ph.peak);
  const Eigen::Vector3d e_rig = laser.plane_normal();  // the sheet's thickness direction
  (void)calc::speckle_sigma_lateral_mm(ph.wavelength_used_nm, 0.5, ph.speckle_contrast);  // checks lambda and C
  for (std::size_t c = 0; c < cameras.size(); ++c) {
    const PhysicsNoiseSpec::PerCamera& pc = ph.cameras[c];
    (void)calc::speckle_sin_u_obs(pc.f_mm, pc.f_number, 1e300);  // checks f and N
    const double pupil = pc.f_mm / pc.f_number;
    // The lens' diffraction blur of the line, a per-camera constant (its square), at the working
    // F-number N (1 + m) of the camera's focus (its principal distance's; m = 0 focused at infinity).
    const double blur_px = calc::diffraction_width_px(ph.wavelength_used_nm, cameras[c].working_f_number(pc.f_number),
                                                      cameras[c].pitch_mm * 1e3);
    // sigma_z = C lambda / (2 pi sin u_obs sin theta) with sin u_obs = (f / N) / (2 dist)
    // (Dorsch et al. 1994; calc::speckle_sigma_z_mm, calc::speckle_sin_u_obs)
    const CameraModel& cam = cameras[c];
    pcs_.push_back({cam.T_cam_from_rig * laser.origin_rig, cam.T_cam_from_rig.linear() * e_rig,
                    ph.speckle_contrast * ph.wavelength_used_nm * 1e-6 / (M_PI * pupil), 0.25 * pupil * pupil,
                    peak_curve(detector, calc::PeakNoise{pc.snr, pc.shot_fraction}),  // checks them
                    blur_px * blur_px,
                    // the closed-form width is the untilted pinhole's: a distorted or a tilted
                    // (Scheimpflug) sensor projects both ends through image_from_camera
                    !cam.K.distortion.is_zero() || cam.K.tilt.on, cam.f_number.has_value()});
  }
  width_table_ = !ph.line_width_vs_distance.empty();
  w0_ = calc::line_width_at_mm(ph.line_width_used_mm, ph.line_width_vs_distance, 0.0);  // checks
}

double detail::PointSigma::defocus2_px2(const CameraModel& cam, const Eigen::Vector3d& P) {
  const double c = cam.blur_px(P);
  return c * c;
}

void detail::PointSigma::throw_too_near(std::size_t ci, double b2) const {
  const PhysicsNoiseSpec::PerCamera& pc = ph_.cameras[ci];
  (void)calc::speckle_sin_u_obs(pc.f_mm, pc.f_number, std::sqrt(b2));  // throws, naming the input
  throw std::logic_error("stripe_sigma: sin u_obs >= 1 accepted by calc::speckle_sin_u_obs");  // not reached
}

double detail::PointSigma::width_at(double dist_mm) const {
  return calc::line_width_at_mm(ph_.line_width_used_mm, ph_.line_width_vs_distance, dist_mm);
}

double detail::PointSigma::projected_width_px(const CameraModel& cam, const Eigen::Vector3d& P,
                                              const Eigen::Vector3d& half) {
  const auto va = cam.K.image_from_camera(P + half);
  const auto vb = cam.K.image_from_camera(P - half);
  return va && vb ? std::abs(va->y() - vb->y()) : 0.0;
}

void detail::stripe_sigma_quantiles(ScanResult& r) {
  tbb::parallel_invoke([&] { r.metrics.sigma_v_px = median_p95(r.sigma_v_px); },
                       [&] { r.metrics.sigma_z_mm = median_p95(r.sigma_z_mm); });
}

// The separate pass over a scan's observations (the scan computes the same values while tracing
// when ScanOptions::physics_noise is set): each point and its height per pixel again by the scan's
// own triangulation of the ideal (u, v), the scan's to the last bit (as measure_range takes it).
void Simulator::stripe_sigma(ScanResult& ideal, const std::vector<CameraModel>& cameras, const LaserModel& laser,
                             const Trajectory& trajectory, const NoiseSpec& noise) const {
  const detail::PointSigma sigma(cameras, laser, noise, impl_->normals);
  const auto& obs = ideal.observations;
  const std::size_t n = obs.size();
  ideal.sigma_v_px.assign(n, 0.0f);
  ideal.sigma_z_mm.assign(n, 0.0f);
  std::vector<detail::Triangulator> tri;
  for (const auto& cam : cameras) tri.emplace_back(cam, laser);
  // Two points at a time where neighbours share the frame and the camera (PointSigma's lanes),
  // else one: the values do not depend on the pairing.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 2048), [&](const auto& r) {
    struct Held {
      std::size_t i;
      Eigen::Vector3d p_cam;
      double dz_dv;
    };
    std::optional<Held> held;
    auto single = [&](const Held& h) {
      const Observation& o = obs[h.i];
      sigma.at(static_cast<std::size_t>(o.camera), h.p_cam, h.dz_dv,
               trajectory.frames[static_cast<std::size_t>(o.frame)].T_rig_from_table.linear(), o.triangle,
               ideal.sigma_v_px[h.i], ideal.sigma_z_mm[h.i]);
    };
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const Observation& o = obs[i];
      const std::size_t ci = static_cast<std::size_t>(o.camera);
      double dz_dv = 0;
      Eigen::Vector3d p_cam;
      if (!tri[ci].point(o.uv.x(), o.uv.y(), &dz_dv, &p_cam)) continue;  // no point: sigma 0
      if (held && obs[held->i].frame == o.frame && obs[held->i].camera == o.camera) {
        const Held& h = *held;
        const Eigen::Matrix3d R =
            sigma.R_cam_from_table(ci, trajectory.frames[static_cast<std::size_t>(o.frame)].T_rig_from_table.linear());
        const auto t = sigma.terms(ci, R, h.p_cam, h.dz_dv, obs[h.i].triangle, p_cam, dz_dv, o.triangle);
        float sv[2], sz[2];
        sigma.finish(ci, t, t, 2, sv, sz);
        ideal.sigma_v_px[h.i] = sv[0], ideal.sigma_z_mm[h.i] = sz[0];
        ideal.sigma_v_px[i] = sv[1], ideal.sigma_z_mm[i] = sz[1];
        held.reset();
        continue;
      }
      if (held) single(*held);
      held = Held{i, p_cam, dz_dv};
    }
    if (held) single(*held);
  });
  detail::stripe_sigma_quantiles(ideal);
}

}  // namespace lts::sim
