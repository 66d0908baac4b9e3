#pragma once
// The sensor's triangulation (private to lts_sim), with the camera's pose and the laser plane
// precomputed once: the pixel's viewing ray (paper eqs. 1-4 inverted, distortion removed) meets
// the laser plane n.x + d = 0 (eq. 5). A tilted sensor (Scheimpflug, calc::SensorTilt) is undone
// in closed form before the distortion, as the projection applies it after. sim::triangulate and sim::triangulation_jacobian use it for
// one pixel; the scan's hot loop keeps one per camera.
#include <cmath>
#include <optional>

#include <Eigen/Core>
#include <Eigen/LU>

#include "lts/sim/simulator.hpp"

namespace lts::sim::detail {

class Triangulator {
 public:
  Triangulator(const CameraModel& cam, const LaserModel& laser)
      : K_(&cam.K),
        R_rig_from_cam_(cam.T_cam_from_rig.linear().transpose()),
        centre_(cam.centre_rig()),
        n_(laser.plane_normal()),
        num_(-(n_.dot(centre_) + laser.plane_d())),
        distorted_(!cam.K.distortion.is_zero()),
        tilted_(cam.K.tilt.on),
        inv_fx_(1 / cam.K.fx_px),
        inv_fy_(1 / cam.K.fy_px),
        F_(ray_columns(cam)),
        n_r1_(n_.dot(F_.col(1))) {}

  // The point on the laser plane seen at pixel (u, v); nullopt when the ray misses the plane.
  // With dz_dv, also the height per pixel of v there: dP_z/dv, the Jacobian's (2, 1) entry below,
  // from the same ray (NaN where the distortion's Jacobian is singular).
  // With p_cam, also the point in the camera frame: t (x, y, 1) on the untilted undistorted path
  // (the ray's own coordinates), else R_cam<-rig (point - centre).
  std::optional<Eigen::Vector3d> point(double u, double v, double* dz_dv = nullptr,
                                       Eigen::Vector3d* p_cam = nullptr) const {
    if (!distorted_) {
      // No distortion (the scan's hot loop): the same ray with one division. With
      // dir = F (x, y, 1), x = (u - cx) / fx, y = (v - cy) / fy and t = num / (n.dir), the column
      // below for d(x, y)/dv = (0, 1/fy) has z = t / fy (F_21 - (n.F_1) (dir_z / (n.dir))).
      // F = R untilted; on a tilted sensor the ray through its point e_z + x a_x + y a_y
      // (calc::SensorTilt::invert) is F (x, y, 1) with F = R [a_x a_y e_z], affine in (x, y) as
      // well, and the point on the plane does not depend on the ray's scale: the same lines.
      const double x = (u - K_->cx_px) * inv_fx_, y = (v - K_->cy_px) * inv_fy_;
      if (tilted_ && !(1 + x * K_->tilt.M(0, 2) + y * K_->tilt.M(1, 2) > 1e-300)) return std::nullopt;  // behind the lens
      const Eigen::Vector3d dir = F_.col(0) * x + F_.col(1) * y + F_.col(2);
      const double denom = n_.dot(dir);
      if (std::abs(denom) < 1e-12) return std::nullopt;
      const double inv = 1 / denom;
      const double t = num_ * inv;
      if (!(t > 0)) return std::nullopt;
      if (dz_dv) *dz_dv = t * inv_fy_ * (F_(2, 1) - n_r1_ * inv * dir.z());
      const Eigen::Vector3d p = centre_ + t * dir;
      if (p_cam) *p_cam = tilted_ ? Eigen::Vector3d(R_rig_from_cam_.transpose() * (p - centre_)) : Eigen::Vector3d(t * x, t * y, t);
      return p;
    }
    const auto r = ray(u, v);
    if (!r) return std::nullopt;
    if (dz_dv) *dz_dv = column(*r, dxy_duv(*r).col(1)).z();
    const Eigen::Vector3d p = centre_ + r->t * r->dir;
    if (p_cam) *p_cam = R_rig_from_cam_.transpose() * (p - centre_);
    return p;
  }

  // d(point)/d(u, v): with r(u, v) = R (x, y, 1), P = c + t r, t = -(n.c + d) / (n.r),
  // dP = t (dr - (n.dr) / (n.r) r), and d(x, y)/d(u, v) = J_distort^-1 diag(1/fx, 1/fy).
  std::optional<Eigen::Matrix<double, 3, 2>> jacobian(double u, double v) const {
    const auto r = ray(u, v);
    if (!r) return std::nullopt;
    const Eigen::Matrix2d d = dxy_duv(*r);
    Eigen::Matrix<double, 3, 2> J;
    for (int k = 0; k < 2; ++k) J.col(k) = column(*r, d.col(k));
    return J;
  }

 private:
  struct Ray {
    Eigen::Vector2d xy;    // undistorted normalized coordinates
    Eigen::Vector2d st;    // sensor coordinates (K^-1 of the pixel)
    Eigen::Vector3d dir;   // R (x, y, 1), rig frame
    double t;              // ray parameter at the laser plane
  };
  std::optional<Ray> ray(double u, double v) const {
    Eigen::Vector2d xy((u - K_->cx_px) / K_->fx_px, (v - K_->cy_px) / K_->fy_px);
    Eigen::Vector2d st = xy;  // sensor coordinates, kept for the tilt's Jacobian
    if (tilted_) {
      const auto d = K_->tilt.invert(xy);
      if (!d) return std::nullopt;
      xy = *d;
    }
    if (distorted_) {
      const auto und = K_->distortion.undistort(xy);
      if (!und) return std::nullopt;
      xy = *und;
    }
    const Eigen::Vector3d dir = R_rig_from_cam_ * Eigen::Vector3d(xy.x(), xy.y(), 1.0);
    const double denom = n_.dot(dir);
    if (std::abs(denom) < 1e-12) return std::nullopt;
    const double t = num_ / denom;
    if (!(t > 0)) return std::nullopt;
    return Ray{xy, st, dir, t};
  }

  // d(x, y)/d(u, v) at the ray's pixel: J_distort^-1 J_untilt diag(1/fx, 1/fy).
  Eigen::Matrix2d dxy_duv(const Ray& r) const {
    Eigen::Matrix2d d = Eigen::Vector2d(1 / K_->fx_px, 1 / K_->fy_px).asDiagonal();
    if (tilted_) d = K_->tilt.invert_jacobian(r.st) * d;
    if (distorted_) d = K_->distortion.jacobian(r.xy).inverse() * d;
    return d;
  }
  // One Jacobian column from d(x, y) along a pixel axis: t (dr - (n.dr) / (n.r) r).
  Eigen::Vector3d column(const Ray& r, const Eigen::Vector2d& dxy) const {
    const Eigen::Vector3d dr = R_rig_from_cam_.leftCols<2>() * dxy;
    return r.t * (dr - (n_.dot(dr) / n_.dot(r.dir)) * r.dir);
  }

  // The fast path's ray columns (point() above): R, or R [a_x a_y e_z] for a tilted sensor.
  static Eigen::Matrix3d ray_columns(const CameraModel& cam) {
    const Eigen::Matrix3d R = cam.T_cam_from_rig.linear().transpose();
    if (!cam.K.tilt.on) return R;
    Eigen::Matrix3d S;
    S << cam.K.tilt.M.row(0).transpose(), cam.K.tilt.M.row(1).transpose(), Eigen::Vector3d::UnitZ();
    return R * S;
  }

  const calc::Intrinsics* K_;
  Eigen::Matrix3d R_rig_from_cam_;
  Eigen::Vector3d centre_;
  Eigen::Vector3d n_;
  double num_;  // -(n.c + d)
  bool distorted_;
  bool tilted_;
  double inv_fx_, inv_fy_;  // 1 / fx, 1 / fy
  Eigen::Matrix3d F_;       // the fast path's ray columns
  double n_r1_;             // n . F_1 (F's second column: the ray's change per unit of y)
};

}  // namespace lts::sim::detail
