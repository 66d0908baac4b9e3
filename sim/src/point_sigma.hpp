#pragma once
// The physics noise model's sigma of one point (private to lts_sim; DESIGN.md "Stripe noise from
// physics", "How a point is computed"): the speckle sigma_z and the peak detector's sigma_v at the
// point's own geometry, by the closed forms of calc/stripe_noise.hpp. One PointSigma per scan or
// per Simulator::stripe_sigma call holds what does not change from point to point (the per-camera
// constants, the calc functions' argument checks done once); `at` is the per-point part, called
// where the point is born (the frame tracer, frame_tracer.cpp) or by the separate pass over a
// scan's observations (Simulator::stripe_sigma, stripe_sigma.cpp), two points at a time. Both give it the same point
// and height per pixel (the scan's triangulation of the ideal (u, v), bit for bit), so both store
// the same floats.
#include <cmath>
#include <cstddef>
#include <memory>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "lts/calc/stripe_noise.hpp"
#include "lts/sim/noise.hpp"
#include "lts/sim/simulator.hpp"

namespace lts::sim::detail {

// Masks and selects over the two lanes of an Eigen::Array2d, branch-free: Eigen 3.4's select
// on an Array2d runs lane by lane, a compare and a branch each (in PointSigma::terms, 7 of them a
// pair; these saved about 2.4 % of the plain scan on the benchmark's plate, docs/BENCHMARKS.md
// 2026-12-22). SSE2 compares and bitwise blends where there are, else the plain lanes; either
// way the same IEEE comparisons (NaN compares false, and unequal to 0), so the same values.
namespace lanes {
using Lanes = Eigen::Array2d;
#if defined(__SSE2__)
struct Mask {
  __m128d m;
};
[[gnu::always_inline]] inline __m128d load(const Lanes& a) { return _mm_loadu_pd(a.data()); }
[[gnu::always_inline]] inline Mask gt(const Lanes& a, const Lanes& b) { return {_mm_cmpgt_pd(load(a), load(b))}; }
[[gnu::always_inline]] inline Mask gt(const Lanes& a, double b) { return {_mm_cmpgt_pd(load(a), _mm_set1_pd(b))}; }
[[gnu::always_inline]] inline Mask nonzero(const Lanes& a) { return {_mm_cmpneq_pd(load(a), _mm_setzero_pd())}; }
[[gnu::always_inline]] inline Mask from(bool b0, bool b1) {
  return {_mm_castsi128_pd(_mm_set_epi64x(-static_cast<long long>(b1), -static_cast<long long>(b0)))};
}
[[gnu::always_inline]] inline Mask operator&(Mask a, Mask b) { return {_mm_and_pd(a.m, b.m)}; }
[[gnu::always_inline]] inline Mask but_not(Mask a, Mask b) { return {_mm_andnot_pd(b.m, a.m)}; }  // a and not b
[[gnu::always_inline]] inline bool any(Mask a) { return _mm_movemask_pd(a.m) != 0; }
[[gnu::always_inline]] inline bool lane(Mask a, int j) { return (_mm_movemask_pd(a.m) >> j) & 1; }
// c ? a : b per lane
[[gnu::always_inline]] inline Lanes select(Mask c, const Lanes& a, const Lanes& b) {
  Lanes r;
  _mm_storeu_pd(r.data(), _mm_or_pd(_mm_and_pd(c.m, load(a)), _mm_andnot_pd(c.m, load(b))));
  return r;
}
#else
struct Mask {
  bool b[2];
};
inline Mask gt(const Lanes& a, const Lanes& b) { return {{a[0] > b[0], a[1] > b[1]}}; }
inline Mask gt(const Lanes& a, double b) { return {{a[0] > b, a[1] > b}}; }
inline Mask nonzero(const Lanes& a) { return {{a[0] != 0, a[1] != 0}}; }
inline Mask from(bool b0, bool b1) { return {{b0, b1}}; }
inline Mask operator&(Mask a, Mask b) { return {{a.b[0] && b.b[0], a.b[1] && b.b[1]}}; }
inline Mask but_not(Mask a, Mask b) { return {{a.b[0] && !b.b[0], a.b[1] && !b.b[1]}}; }
inline bool any(Mask a) { return a.b[0] || a.b[1]; }
inline bool lane(Mask a, int j) { return a.b[j]; }
inline Lanes select(Mask c, const Lanes& a, const Lanes& b) { return Lanes(c.b[0] ? a[0] : b[0], c.b[1] ? a[1] : b[1]); }
#endif
inline Lanes select(Mask c, const Lanes& a, double b) { return select(c, a, Lanes::Constant(b)); }
}  // namespace lanes

class PointSigma {
 public:
  // Checks noise against the cameras (model physics, one parameter set per camera) and each
  // parameter once, as the calc closed forms do (std::invalid_argument naming it). Keeps
  // references to cameras, the physics parameters and normals (the part's triangle normals, table
  // frame, unit).
  PointSigma(const std::vector<CameraModel>& cameras, const LaserModel& laser, const NoiseSpec& noise,
             const std::vector<Eigen::Vector3d>& normals);

  // Points' sigmas in two steps, two points at a time (lanes 0 and 1 of Eigen::Array2d, which
  // Eigen computes as one SSE2 / NEON packet of two doubles: the same IEEE operations in the same
  // order for both lanes, so a point's value does not depend on its partner; a single point is
  // passed as both). A caller with many points runs the first step over all of them, then the
  // second, whose division, table lookups and square root then overlap from pair to pair (the
  // first step has none on its common path). Terms: each part of the sigma as a quotient,
  // num / den, per lane; g = 0 where the point has no sigma. Its members are left uninitialised
  // by default (a buffer of them is filled by terms, not first zeroed); terms sets them all.
  using Lanes = Eigen::Array2d;
  struct Terms {
    Lanes g;                         // |dZ/dv|, mm per px
    Lanes speckle_num, speckle_den;  // the speckle's sigma_v^2 = num / den
    Lanes width_num, width_den;      // the line's geometric width on the sensor, px
    Lanes blur2;                     // the lens' blur (1/e^2 width) squared, px^2
  };

  // The sigma of v (px) and of the height (mm) of a point of camera ci: p_cam its point (the
  // camera's frame) and dz_dv its height per pixel of v, both from the scan's triangulation of the
  // ideal (u, v) (Triangulator::point's p_cam);
  // R_rig_from_table the frame's rotation, triangle the hit part triangle. (0, 0) where dz_dv is
  // not finite or 0 (the point's v moves no height). Throws std::invalid_argument, naming the
  // input, where the point is so near the camera's pupil that sin u_obs >= 1.
  void at(std::size_t ci, const Eigen::Vector3d& p_cam, double dz_dv, const Eigen::Matrix3d& R_rig_from_table,
          int triangle, float& sigma_v_px, float& sigma_z_mm) const {
    const Eigen::Matrix3d R = R_cam_from_table(ci, R_rig_from_table);
    const Terms t = terms(ci, R, p_cam, dz_dv, triangle, p_cam, dz_dv, triangle);
    finish(ci, t, t, 1, &sigma_v_px, &sigma_z_mm);
  }

  // The rotation terms takes: camera ci's from the table's, for a frame's R_rig_from_table.
  Eigen::Matrix3d R_cam_from_table(std::size_t ci, const Eigen::Matrix3d& R_rig_from_table) const {
    return cameras_[ci].T_cam_from_rig.linear() * R_rig_from_table;
  }

  // The first step for two points of camera ci in one frame (at's arguments per point, the
  // frame's rotation as R_cam_from_table above; the same throw): their geometry, in the camera
  // frame.
  [[gnu::always_inline]] Terms terms(std::size_t ci, const Eigen::Matrix3d& R_cam_from_table,
                                     const Eigen::Vector3d& p0_cam, double dz_dv0, int triangle0,
                                     const Eigen::Vector3d& p1_cam, double dz_dv1, int triangle1) const {
    Terms t{Lanes::Zero(), Lanes::Zero(), Lanes::Ones(), Lanes::Zero(), Lanes::Ones(), Lanes::Zero()};
    const bool ok0 = std::isfinite(dz_dv0) && dz_dv0 != 0, ok1 = std::isfinite(dz_dv1) && dz_dv1 != 0;
    if (!ok0 && !ok1) return t;
    const lanes::Mask ok = lanes::from(ok0, ok1);
    const CameraModel& cam = cameras_[ci];
    const PerCamera& k = pcs_[ci];
    const Lanes g = Lanes(dz_dv0, dz_dv1).abs();
    // The points in the camera frame, whose origin is the camera centre.
    const Lanes Px(p0_cam.x(), p1_cam.x()), Py(p0_cam.y(), p1_cam.y()), Pz(p0_cam.z(), p1_cam.z());
    // Each term below is a quotient num / den; finish divides both by one division (a point
    // costs one division and one square root; DESIGN.md "How a point is computed").
    // Speckle: a = P to the laser, b = P to the camera centre = -P (dist = |P|), theta between
    // them: |a x b| = |a| |b| sin(theta), so dist / sin(theta) = |P|^2 sqrt(|a|^2 / |a x P|^2), and
    // the speckle's sigma_v^2 = (speckle_k dist / sin(theta) / g)^2 = (speckle_k |P|^2)^2 |a|^2 / (|a x P|^2 g^2).
    const Lanes ax = k.laser_origin_cam.x() - Px, ay = k.laser_origin_cam.y() - Py, az = k.laser_origin_cam.z() - Pz;
    const Lanes a2 = ax * ax + ay * ay + az * az, b2 = Px * Px + Py * Py + Pz * Pz;
    const Lanes sx = ay * Pz - az * Py, sy = az * Px - ax * Pz, sz = ax * Py - ay * Px;
    const Lanes s2 = sx * sx + sy * sy + sz * sz;
    const lanes::Mask speckle = lanes::gt(s2, kSin2Min * a2 * b2);
    // sin u_obs >= 1: throws, naming the input
    if (const lanes::Mask near = lanes::but_not(ok & speckle, lanes::gt(b2, k.dist_min2_mm2)); lanes::any(near))
      throw_too_near(ci, b2[lanes::lane(near, 0) ? 0 : 1]);
    const Lanes kb = k.speckle_k * b2;
    t.speckle_num = lanes::select(speckle, kb * kb * a2, 0.0);
    t.speckle_den = lanes::select(speckle, s2 * (g * g), 1.0);
    // The line's width on the sensor: the sheet (thickness w along the plane normal e) cuts the
    // surface (unit normal n) in a strip across the line, direction n x (n x e) / |n x e| =
    // (n (n.e) - e) / |n x e|, w / |n x e| long; its two ends P +- H, H = d w / (2 c2),
    // d = n (n.e) - e, c2 = |n x e|^2 (both unchanged by n -> -n: no side of the surface to
    // choose), projected by the camera give the width along v.
    const Lanes w = width_table_ ? Lanes(width_at(std::sqrt(a2[0])), width_at(std::sqrt(a2[1]))) : Lanes::Constant(w0_);
    const Eigen::Vector3d& m0 = normals_[static_cast<std::size_t>(triangle0)];
    const Eigen::Vector3d& m1 = normals_[static_cast<std::size_t>(triangle1)];
    const Lanes mx(m0.x(), m1.x()), my(m0.y(), m1.y()), mz(m0.z(), m1.z());
    const Eigen::Matrix3d& R = R_cam_from_table;
    const Lanes nx = R(0, 0) * mx + R(0, 1) * my + R(0, 2) * mz;
    const Lanes ny = R(1, 0) * mx + R(1, 1) * my + R(1, 2) * mz;
    const Lanes nz = R(2, 0) * mx + R(2, 1) * my + R(2, 2) * mz;
    const double ex = k.e_cam.x(), ey = k.e_cam.y(), ez = k.e_cam.z();
    const Lanes ne = nx * ex + ny * ey + nz * ez;
    const Lanes dx = nx * ne - ex, dy = ny * ne - ey, dz = nz * ne - ez;
    // c2 = |n x e|^2 = |n x (n x e)|^2 = |d|^2 for a unit n (d = -n x (n x e)): d's own square,
    // without the cross product, and without the cancellation of 1 - (n.e)^2 near tangency
    const Lanes c2 = dx * dx + dy * dy + dz * dz;
    const lanes::Mask strip = lanes::gt(c2, 1e-12);  // |n x e| > 1e-6: the sheet not tangent to the surface
    if (!k.projected) {
      // v = fy Y / Z + cy at P +- H, H = d s, s = w / (2 c2):
      // v+ - v- = 2 fy s (d_y P_z - P_y d_z) / (P_z^2 - s^2 d_z^2) = fy w c2 (d_y P_z - P_y d_z) /
      // (c2^2 P_z^2 - w^2 d_z^2 / 4), both ends in front of the camera when P_z > s |d_z|, i.e.
      // P_z > 0 and that denominator > 0 (calc::Intrinsics::image_from_camera, paper eqs. 1-2).
      const Lanes den = (c2 * Pz) * (c2 * Pz) - 0.25 * (w * dz) * (w * dz);
      const lanes::Mask seen = strip & lanes::gt(Pz, 0.0) & lanes::gt(den, 0.0);  // else no geometric width (the blur's alone)
      t.width_num = lanes::select(seen, (cam.K.fy_px * w * c2 * (dy * Pz - Py * dz)).abs(), 0.0);
      t.width_den = lanes::select(seen, den, 1.0);
    } else {
      const Lanes s = 0.5 * w / c2;
      for (int j = 0; j < 2; ++j)
        t.width_num[j] = lanes::lane(strip, j) ? projected_width_px(cam, Eigen::Vector3d(Px[j], Py[j], Pz[j]),
                                                       Eigen::Vector3d(dx[j], dy[j], dz[j]) * s[j])
                                  : 0.0;
    }
    // The lens' blur, in quadrature with the geometric width in finish (calc::line_width_on_sensor_px):
    // diffraction, and with an aperture the point's blur circle c (its Gaussian's 1/e^2 width c).
    t.blur2 = Lanes::Constant(k.blur2_px2);
    if (k.aperture)
      for (int j = 0; j < 2; ++j) t.blur2[j] += defocus2_px2(cam, Eigen::Vector3d(Px[j], Py[j], Pz[j]));
    t.g = lanes::select(ok, g, 0.0);
    return t;
  }

  // The second step: the sigmas of two pairs' first `points` points (1 to 4: t0's lanes, then
  // t1's) into sigma_v_px[0..], sigma_z_mm[0..]; a single pair is passed as both. The quotients
  // and the width's square in double, the peak detector's sigma_v read at that square
  // (calc::PeakSigmaCurve::sigma_at_width_squared: no square root), then the one square root in
  // float, four points in one SSE packet (each lane the correctly rounded root of its double
  // rounded to float, IEEE 754: a lane's value does not depend on its partners, with or without
  // SSE). The sigmas are stored as float; the float root costs them at most a few float ulps
  // (the tests bound them at 1e-6 relative, 1/500 of the curve's own interpolation error;
  // DESIGN.md "How a point is computed").
  [[gnu::always_inline]] void finish(std::size_t ci, const Terms& t0, const Terms& t1, int points,
                                     float* sigma_v_px, float* sigma_z_mm) const {
    // num_s / den_s and num_w / den_w by the one reciprocal of den_s den_w (both are products of
    // a few millimetre-scale squares: far from a double's overflow and underflow).
    const Lanes inv0 = 1.0 / (t0.speckle_den * t0.width_den), inv1 = 1.0 / (t1.speckle_den * t1.width_den);
    const Lanes wg0 = t0.width_num * t0.speckle_den * inv0, wg1 = t1.width_num * t1.speckle_den * inv1;
    // The line's width on the sensor squared: the geometric width and the blur in quadrature
    // (calc::line_width_on_sensor_px); below the curve's floor, NaN too, the floor's value; a
    // lane without a point reads the floor.
    const Lanes u0 = lanes::select(lanes::nonzero(t0.g), wg0 * wg0 + t0.blur2, 0.0);
    const Lanes u1 = lanes::select(lanes::nonzero(t1.g), wg1 * wg1 + t1.blur2, 0.0);
    const calc::PeakSigmaCurve& peak = *pcs_[ci].peak;
    const Lanes p0(peak.sigma_at_width_squared(u0[0]), peak.sigma_at_width_squared(u0[1]));
    const Lanes p1(peak.sigma_at_width_squared(u1[0]), peak.sigma_at_width_squared(u1[1]));
    const Quad sv = sqrt4(p0 * p0 + t0.speckle_num * t0.width_den * inv0, p1 * p1 + t1.speckle_num * t1.width_den * inv1);
    const double g[4] = {t0.g[0], t0.g[1], t1.g[0], t1.g[1]};
    for (int j = 0; j < points; ++j) {
      const bool has = g[j] != 0;
      sigma_v_px[j] = has ? sv.v[j] : 0.0f;
      sigma_z_mm[j] = has ? static_cast<float>(static_cast<double>(sv.v[j]) * g[j]) : 0.0f;
    }
  }

 private:
  // Four floats: the square roots of two pairs of doubles, each rounded to float.
  struct Quad {
    alignas(16) float v[4];
  };
  [[gnu::always_inline]] static Quad sqrt4(const Lanes& a, const Lanes& b) {
    Quad q;
#if defined(__SSE2__)
    const __m128 f = _mm_movelh_ps(_mm_cvtpd_ps(_mm_loadu_pd(a.data())), _mm_cvtpd_ps(_mm_loadu_pd(b.data())));
    _mm_store_ps(q.v, _mm_sqrt_ps(f));
#else
    for (int j = 0; j < 2; ++j) q.v[j] = std::sqrt(static_cast<float>(a[j])), q.v[2 + j] = std::sqrt(static_cast<float>(b[j]));
#endif
    return q;
  }

  struct PerCamera {
    Eigen::Vector3d laser_origin_cam;  // the laser's origin in the camera frame
    Eigen::Vector3d e_cam;             // the laser plane's normal in the camera frame
    double speckle_k;       // C lambda / (pi f / N), mm: sigma_z,speckle = speckle_k dist / sin(theta)
    double dist_min2_mm2;   // (f / N / 2)^2: a point this close to the pupil has sin u_obs >= 1
    std::shared_ptr<const calc::PeakSigmaCurve> peak;  // the peak detector's sigma_v over the width (peak_curve)
    double blur2_px2;  // the lens' diffraction blur (1/e^2 full width, calc::diffraction_width_px) squared
    bool projected;    // lens distortion or a tilted sensor: the width through the projection
    bool aperture;     // the camera has an aperture: the point's blur circle widens the line
  };
  // sin(1e-9)^2: the triangulation angle theta within 1e-9 rad of 0 or pi has no speckle term
  static constexpr double kSin2Min = 1e-18;

  // The rarer branches, out of line (stripe_sigma.cpp).
  [[noreturn]] void throw_too_near(std::size_t ci, double b2) const;
  double width_at(double dist_mm) const;  // the width table at the distance from the laser
  // the blur circle's diameter squared (px^2) at the camera-frame point P, CameraModel::blur_px
  // (out of line, so that a camera without an aperture keeps its registers)
  [[gnu::noinline]] static double defocus2_px2(const CameraModel& cam, const Eigen::Vector3d& P);
  // the geometric width |v(P + half) - v(P - half)| through the camera's projection, camera
  // frame; 0 where an end is behind the camera
  static double projected_width_px(const CameraModel& cam, const Eigen::Vector3d& P, const Eigen::Vector3d& half);

  const std::vector<CameraModel>& cameras_;
  const PhysicsNoiseSpec& ph_;
  const std::vector<Eigen::Vector3d>& normals_;
  std::vector<PerCamera> pcs_;
  bool width_table_ = false;
  double w0_ = 0;
};

// The quantiles of r.sigma_v_px and r.sigma_z_mm into r.metrics: median and p95 (nearest rank,
// as the resolution quantiles; at_q = p95), by a radix select (stripe_sigma.cpp).
void stripe_sigma_quantiles(ScanResult& r);

}  // namespace lts::sim::detail
