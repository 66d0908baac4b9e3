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

  // The sigma of v (px) and of the height (mm) of a point of camera ci: p its point (rig frame)
  // and dz_dv its height per pixel of v, both from the scan's triangulation of the ideal (u, v);
  // R_rig_from_table the frame's rotation, triangle the hit part triangle. (0, 0) where dz_dv is
  // not finite or 0 (the point's v moves no height). Throws std::invalid_argument, naming the
  // input, where the point is so near the camera's pupil that sin u_obs >= 1.
  [[gnu::always_inline]] void at(std::size_t ci, const Eigen::Vector3d& p, double dz_dv,
                                 const Eigen::Matrix3d& R_rig_from_table, int triangle, float& sigma_v_px,
                                 float& sigma_z_mm) const {
    sigma_v_px = sigma_z_mm = 0.0f;
    if (!std::isfinite(dz_dv) || dz_dv == 0) return;
    const CameraModel& cam = cameras_[ci];
    const PerCamera& k = pcs_[ci];
    const double g = std::abs(dz_dv);
    // Speckle: a = p to the laser, b = p to the camera centre (dist = |b|), theta between them:
    // |a x b| = |a| |b| sin(theta), so dist / sin(theta) = |b|^2 sqrt(|a|^2 / |a x b|^2).
    const Eigen::Vector3d a = laser_origin_rig_ - p;
    const Eigen::Vector3d b = k.centre_rig - p;
    const double a2 = a.squaredNorm(), b2 = b.squaredNorm();
    const double s2 = a.cross(b).squaredNorm();
    double sz_speckle = 0;
    if (s2 > kSin2Min * a2 * b2) {
      if (!(b2 > k.dist_min2_mm2)) throw_too_near(ci, b2);  // sin u_obs >= 1: throws, naming the input
      sz_speckle = k.speckle_k * b2 * std::sqrt(a2 / s2);
    }
    // The line's width on the sensor: the sheet (thickness w along the plane normal e) cuts the
    // surface (unit normal n, towards the laser) in a strip across the line, direction
    // t = n x (n x e) / |n x e| = (n (n.e) - e) / |n x e|, w / |t.e| = w / |n x e| long; its
    // two ends p +- h, h = t w / (2 |n x e|) = (n (n.e) - e) w / (2 |n x e|^2), projected by the
    // camera give the width along v.
    const double w = width_table_ ? width_at(std::sqrt(a2)) : w0_;
    Eigen::Vector3d nrm = R_rig_from_table * normals_[static_cast<std::size_t>(triangle)];
    if (nrm.dot(a) < 0) nrm = -nrm;
    double w_px = 0;  // the geometric width (0 where the sheet is tangent or an end is behind the camera)
    const double c2 = nrm.cross(e_).squaredNorm();
    if (c2 > 1e-12) {  // |n x e| > 1e-6: the sheet not tangent to the surface
      const Eigen::Vector3d half = (nrm * nrm.dot(e_) - e_) * (0.5 * w / c2);
      if (!k.distorted) {
        // v = fy Y / Z + cy at X_cam = P +- H: v+ - v- = 2 fy (H_y P_z - P_y H_z) / (P_z^2 - H_z^2), in front
        // of the camera when P_z +- H_z > 0 (calc::Intrinsics::image_from_camera, paper eqs. 1-2).
        const Eigen::Vector3d P = cam.T_cam_from_rig * p, H = cam.T_cam_from_rig.linear() * half;
        const double za = P.z() + H.z(), zb = P.z() - H.z();
        if (za > 0 && zb > 0)
          w_px = std::abs(2 * cam.K.fy_px * (H.y() * P.z() - P.y() * H.z()) / (za * zb));
      } else {
        w_px = distorted_width_px(cam, p, half);
      }
    }
    // The lens' blur in quadrature, floored (calc::line_width_on_sensor_px): diffraction, and with
    // an aperture the depth of field's blur circle c (its Gaussian's 1/e^2 width c).
    const double blur2 = k.aperture ? k.blur2_px2 + defocus2_px2(cam, p) : k.blur2_px2;
    w_px = std::max(calc::kMinLineWidthPx, std::sqrt(w_px * w_px + blur2));
    const double sv_peak = k.peak(w_px);
    const double sv_speckle = sz_speckle / g;
    const double sv = std::sqrt(sv_peak * sv_peak + sv_speckle * sv_speckle);
    sigma_v_px = static_cast<float>(sv);
    sigma_z_mm = static_cast<float>(sv * g);
  }

 private:
  struct PerCamera {
    Eigen::Vector3d centre_rig;
    double speckle_k;       // C lambda / (pi f / N), mm: sigma_z,speckle = speckle_k dist / sin(theta)
    double dist_min2_mm2;   // (f / N / 2)^2: a point this close to the pupil has sin u_obs >= 1
    calc::PeakSigmaCurve peak;  // the peak detector's sigma_v over the width, at the camera's snr
    double blur2_px2;       // the lens' blur (1/e^2 full width, calc::diffraction_width_px) squared
    bool distorted;  // lens distortion or a tilted sensor: the width through image_from_camera
    bool aperture;   // the camera has an aperture: the point's blur circle widens the line
  };
  // sin(1e-9)^2: the triangulation angle theta within 1e-9 rad of 0 or pi has no speckle term
  static constexpr double kSin2Min = 1e-18;

  // The rarer branches, out of line (stripe_sigma.cpp).
  [[noreturn]] void throw_too_near(std::size_t ci, double b2) const;
  double width_at(double dist_mm) const;  // the width table at the distance from the laser
  // the blur circle's diameter squared (px^2) at p, CameraModel::blur_px (out of line, so that a
  // camera without an aperture keeps its registers)
  [[gnu::noinline, gnu::cold]] static double defocus2_px2(const CameraModel& cam, const Eigen::Vector3d& p);
  // the geometric width through the distortion; 0 where an end is behind the camera
  static double distorted_width_px(const CameraModel& cam, const Eigen::Vector3d& p, const Eigen::Vector3d& half);

  const std::vector<CameraModel>& cameras_;
  const PhysicsNoiseSpec& ph_;
  const std::vector<Eigen::Vector3d>& normals_;
  Eigen::Vector3d laser_origin_rig_;
  Eigen::Vector3d e_;  // the sheet's thickness direction (the laser plane's normal)
  std::vector<PerCamera> pcs_;
  bool width_table_ = false;
  double w0_ = 0;
};

// The quantiles of r.sigma_v_px and r.sigma_z_mm into r.metrics: median and p95 (nearest rank,
// as the resolution quantiles; at_q = p95), by a radix select (stripe_sigma.cpp).
void stripe_sigma_quantiles(ScanResult& r);

}  // namespace lts::sim::detail
