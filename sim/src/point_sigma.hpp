#pragma once
// The physics noise model's sigma of one point (private to lts_sim; DESIGN.md "Stripe noise from
// physics", "How a point is computed"): the speckle sigma_z and the peak detector's sigma_v at the
// point's own geometry, by the closed forms of calc/stripe_noise.hpp. One PointSigma per scan or
// per Simulator::stripe_sigma call holds what does not change from point to point (the per-camera
// constants, the calc functions' argument checks done once); `at` is the per-point part, called
// where the point is born (the frame tracer, frame_tracer.cpp) or by the separate pass over a
// scan's observations (Simulator::stripe_sigma, stripe_sigma.cpp). Both give it the same point
// and height per pixel (the scan's triangulation of the ideal (u, v), bit for bit), so both store
// the same floats.
#include <cmath>
#include <cstddef>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "lts/calc/stripe_noise.hpp"
#include "lts/sim/noise.hpp"
#include "lts/sim/simulator.hpp"

namespace lts::sim::detail {

class PointSigma {
 public:
  // Checks noise against the cameras (model physics, one parameter set per camera) and each
  // parameter once, as the calc closed forms do (std::invalid_argument naming it). Keeps
  // references to cameras, the physics parameters and normals (the part's triangle normals, table
  // frame, unit).
  PointSigma(const std::vector<CameraModel>& cameras, const LaserModel& laser, const NoiseSpec& noise,
             const std::vector<Eigen::Vector3d>& normals);

  // A point's sigma in two steps, so that a caller with many points can run the first over all of
  // them and then the second, whose division, table lookup and square root then overlap from
  // point to point (the first step has none of them on its common path). Terms: each part of the
  // sigma as a quotient, num / den; g = 0 where the point has no sigma.
  struct Terms {
    double g = 0;  // |dZ/dv|, mm per px
    double speckle_num = 0, speckle_den = 1;  // the speckle's sigma_v^2 = speckle_num / speckle_den
    double width_num = 0, width_den = 1;      // the line's width on the sensor, px
  };

  // The sigma of v (px) and of the height (mm) of a point of camera ci: p its point (rig frame)
  // and dz_dv its height per pixel of v, both from the scan's triangulation of the ideal (u, v);
  // R_rig_from_table the frame's rotation, triangle the hit part triangle. (0, 0) where dz_dv is
  // not finite or 0 (the point's v moves no height). Throws std::invalid_argument, naming the
  // input, where the point is so near the camera's pupil that sin u_obs >= 1.
  [[gnu::always_inline]] void at(std::size_t ci, const Eigen::Vector3d& p, double dz_dv,
                                 const Eigen::Matrix3d& R_rig_from_table, int triangle, float& sigma_v_px,
                                 float& sigma_z_mm) const {
    finish(ci, terms(ci, p, dz_dv, R_cam_from_table(ci, R_rig_from_table), triangle), sigma_v_px, sigma_z_mm);
  }

  // The rotation terms takes: camera ci's from the table's, for a frame's R_rig_from_table.
  Eigen::Matrix3d R_cam_from_table(std::size_t ci, const Eigen::Matrix3d& R_rig_from_table) const {
    return cameras_[ci].T_cam_from_rig.linear() * R_rig_from_table;
  }

  // at's first step: the point's geometry, in camera ci's frame (the same arguments but the
  // frame's rotation as R_cam_from_table above, and the same throw).
  [[gnu::always_inline]] Terms terms(std::size_t ci, const Eigen::Vector3d& p, double dz_dv,
                                     const Eigen::Matrix3d& R_cam_from_table, int triangle) const {
    Terms t;
    if (!std::isfinite(dz_dv) || dz_dv == 0) return t;
    const CameraModel& cam = cameras_[ci];
    const PerCamera& k = pcs_[ci];
    const double g = std::abs(dz_dv);
    // Each term below is a quotient num / den; finish divides both by one division (a point
    // costs one division and one square root; DESIGN.md "How a point is computed").
    // The point in the camera frame, whose origin is the camera centre.
    const Eigen::Vector3d P = cam.T_cam_from_rig * p;
    // Speckle: a = P to the laser, b = P to the camera centre = -P (dist = |P|), theta between
    // them: |a x b| = |a| |b| sin(theta), so dist / sin(theta) = |P|^2 sqrt(|a|^2 / |a x P|^2), and
    // the speckle's sigma_v^2 = (speckle_k dist / sin(theta) / g)^2 = (speckle_k |P|^2)^2 |a|^2 / (|a x P|^2 g^2).
    const Eigen::Vector3d a = k.laser_origin_cam - P;
    const double a2 = a.squaredNorm(), b2 = P.squaredNorm();
    const double s2 = a.cross(P).squaredNorm();
    if (s2 > kSin2Min * a2 * b2) {
      if (!(b2 > k.dist_min2_mm2)) throw_too_near(ci, b2);  // sin u_obs >= 1: throws, naming the input
      const double kb = k.speckle_k * b2;
      t.speckle_num = kb * kb * a2;
      t.speckle_den = s2 * (g * g);
    }
    // The line's width on the sensor: the sheet (thickness w along the plane normal e) cuts the
    // surface (unit normal n) in a strip across the line, direction n x (n x e) / |n x e| =
    // (n (n.e) - e) / |n x e|, w / |n x e| long; its two ends P +- H, H = d w / (2 c2),
    // d = n (n.e) - e, c2 = |n x e|^2 (both unchanged by n -> -n: no side of the surface to
    // choose), projected by the camera give the width along v.
    const double w = width_table_ ? width_at(std::sqrt(a2)) : w0_;
    const Eigen::Vector3d n = R_cam_from_table * normals_[static_cast<std::size_t>(triangle)];
    t.width_num = calc::kMinLineWidthPx;
    const double ne = n.dot(k.e_cam);
    const double c2 = n.cross(k.e_cam).squaredNorm();
    if (c2 > 1e-12) {  // |n x e| > 1e-6: the sheet not tangent to the surface
      const Eigen::Vector3d d = n * ne - k.e_cam;
      if (!k.projected) {
        // v = fy Y / Z + cy at P +- H, H = d s, s = w / (2 c2):
        // v+ - v- = 2 fy s (d_y P_z - P_y d_z) / (P_z^2 - s^2 d_z^2) = fy w c2 (d_y P_z - P_y d_z) /
        // (c2^2 P_z^2 - w^2 d_z^2 / 4), both ends in front of the camera when P_z > s |d_z|, i.e.
        // P_z > 0 and that denominator > 0 (calc::Intrinsics::image_from_camera, paper eqs. 1-2).
        const double den = (c2 * P.z()) * (c2 * P.z()) - 0.25 * (w * d.z()) * (w * d.z());
        if (P.z() > 0 && den > 0) {
          t.width_num = std::abs(cam.K.fy_px * w * c2 * (d.y() * P.z() - P.y() * d.z()));
          t.width_den = den;
        }
      } else {
        t.width_num = projected_width_px(cam, P, d * (0.5 * w / c2));
      }
    }
    t.g = g;
    return t;
  }

  // at's second step: the sigma from the point's terms.
  [[gnu::always_inline]] void finish(std::size_t ci, const Terms& t, float& sigma_v_px, float& sigma_z_mm) const {
    if (t.g == 0) {
      sigma_v_px = sigma_z_mm = 0.0f;
      return;
    }
    // num_s / den_s and num_w / den_w by the one reciprocal of den_s den_w (both are products of
    // a few millimetre-scale squares: far from a double's overflow and underflow).
    const double inv = 1 / (t.speckle_den * t.width_den);
    const double w_px = std::max(calc::kMinLineWidthPx, t.width_num * t.speckle_den * inv);
    const double sv_peak = pcs_[ci].peak(w_px);
    const double sv2_speckle = t.speckle_num * t.width_den * inv;
    const double sv = std::sqrt(sv_peak * sv_peak + sv2_speckle);
    sigma_v_px = static_cast<float>(sv);
    sigma_z_mm = static_cast<float>(sv * t.g);
  }

 private:
  struct PerCamera {
    Eigen::Vector3d laser_origin_cam;  // the laser's origin in the camera frame
    Eigen::Vector3d e_cam;             // the laser plane's normal in the camera frame
    double speckle_k;       // C lambda / (pi f / N), mm: sigma_z,speckle = speckle_k dist / sin(theta)
    double dist_min2_mm2;   // (f / N / 2)^2: a point this close to the pupil has sin u_obs >= 1
    calc::PeakSigmaCurve peak;  // the peak detector's sigma_v over the width, at the camera's snr
    bool projected;  // lens distortion or a tilted sensor: the width through the projection
  };
  // sin(1e-9)^2: the triangulation angle theta within 1e-9 rad of 0 or pi has no speckle term
  static constexpr double kSin2Min = 1e-18;

  // The rarer branches, out of line (stripe_sigma.cpp).
  [[noreturn]] void throw_too_near(std::size_t ci, double b2) const;
  double width_at(double dist_mm) const;  // the width table at the distance from the laser
  // |v(P + half) - v(P - half)| through the camera's projection, camera frame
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
