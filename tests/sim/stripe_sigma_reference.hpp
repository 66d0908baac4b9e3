#pragma once
// An oracle for Simulator::stripe_sigma (DESIGN.md "Stripe noise from physics"): each point's
// sigma written the plain way, every term through the calc closed form it names
// (calc::speckle_sin_u_obs, calc::speckle_sigma_z_mm, calc::line_width_at_mm,
// calc::Intrinsics::image_from_camera, calc::working_f_number, calc::diffraction_width_px,
// calc::line_width_on_sensor_px, calc::PeakSigmaCurve) at every point, the normal from the triangle's vertices, nothing
// precomputed. It is the simulator's first implementation (before the
// per-call constants of 2026-12-22), kept here so that tests/sim/test_stripe_sigma.cpp can check
// the fast one against it bit for bit and bench/bench_noise_models.cpp can time both in one run.
// Needs sim/src on the include path (the triangulation's private header).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "lts/calc/optics.hpp"
#include "lts/calc/stripe_noise.hpp"
#include "lts/sim/scene.hpp"
#include "lts/sim/simulator.hpp"
#include "triangulation.hpp"

namespace lts::test {

struct ReferenceSigma {
  std::vector<float> sigma_v_px, sigma_z_mm;
};

inline ReferenceSigma reference_stripe_sigma(const sim::Simulator& simulator, const sim::ScanResult& ideal,
                                             const std::vector<sim::CameraModel>& cameras, const sim::LaserModel& laser,
                                             const sim::Trajectory& trajectory, const sim::NoiseSpec& noise) {
  const sim::PhysicsNoiseSpec& ph = noise.physics;
  const calc::PeakDetector detector = calc::parse_peak_detector(ph.peak);
  const sim::Mesh& part = simulator.part_table();
  const auto& obs = ideal.observations;
  const std::size_t n = obs.size();
  ReferenceSigma out;
  out.sigma_v_px.assign(n, 0.0f);
  out.sigma_z_mm.assign(n, 0.0f);
  std::vector<sim::detail::Triangulator> tri;
  for (const auto& cam : cameras) tri.emplace_back(cam, laser);
  const Eigen::Vector3d e = laser.plane_normal();
  // The peak detector's sigma_v through calc's curve of it at each camera's snr (what the scan's
  // physics noise evaluates; the curve against calc::peak_sigma_v_px is tests/calc's).
  std::vector<calc::PeakSigmaCurve> peak;
  for (const auto& pc : ph.cameras) peak.emplace_back(detector, calc::PeakNoise{pc.snr, pc.shot_fraction});
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 2048), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const sim::Observation& o = obs[i];
      const sim::CameraModel& cam = cameras[static_cast<std::size_t>(o.camera)];
      const sim::PhysicsNoiseSpec::PerCamera& pc = ph.cameras[static_cast<std::size_t>(o.camera)];
      const sim::FramePose& pose = trajectory.frames[static_cast<std::size_t>(o.frame)];
      const Eigen::Vector3d p = pose.T_rig_from_table * o.ideal_table;
      double dz_dv = 0;
      if (!tri[static_cast<std::size_t>(o.camera)].point(o.uv.x(), o.uv.y(), &dz_dv) || !std::isfinite(dz_dv) ||
          dz_dv == 0)
        continue;
      const double g = std::abs(dz_dv);
      const Eigen::Vector3d to_laser = (laser.origin_rig - p).normalized();
      Eigen::Vector3d to_cam = cam.centre_rig() - p;
      const double dist = to_cam.norm();
      to_cam /= dist;
      const double theta = std::acos(std::clamp(to_laser.dot(to_cam), -1.0, 1.0));
      double sz_speckle = 0;
      if (theta > 1e-9 && theta < M_PI - 1e-9)
        sz_speckle = calc::speckle_sigma_z_mm(ph.wavelength_used_nm, calc::speckle_sin_u_obs(pc.f_mm, pc.f_number, dist),
                                              theta, ph.speckle_contrast);
      const double w = calc::line_width_at_mm(ph.line_width_used_mm, ph.line_width_vs_distance,
                                              (p - laser.origin_rig).norm());
      Eigen::Vector3d nrm = pose.T_rig_from_table.linear() * part.triangle_normal(o.triangle);
      if (nrm.dot(to_laser) < 0) nrm = -nrm;
      double w_px = 0;  // the geometric width
      const Eigen::Vector3d L = nrm.cross(e);
      if (L.norm() > 1e-9) {
        const Eigen::Vector3d t = nrm.cross(L.normalized()).normalized();
        const double te = std::abs(t.dot(e));
        if (te > 1e-6) {
          const Eigen::Vector3d half = t * (0.5 * w / te);
          const auto a = cam.K.image_from_camera(cam.T_cam_from_rig * (p + half));
          const auto b = cam.K.image_from_camera(cam.T_cam_from_rig * (p - half));
          if (a && b) w_px = std::abs(a->y() - b->y());
        }
      }
      // seen with the lens' diffraction blur (at the working F-number N (1 + m), m at the camera's
      // focus, 0 focused at infinity) and, with an aperture, the blur circle (DESIGN.md "Optics")
      const double n_w = calc::working_f_number(pc.f_number, cam.focus_mm ? calc::magnification(cam.f_mm, *cam.focus_mm) : 0.0);
      w_px = calc::line_width_on_sensor_px(w_px, calc::diffraction_width_px(ph.wavelength_used_nm, n_w, cam.pitch_mm * 1e3),
                                           cam.f_number ? cam.blur_px(cam.T_cam_from_rig * p) : 0.0);
      const double sv_peak = peak[static_cast<std::size_t>(o.camera)](w_px);
      const double sv_speckle = sz_speckle / g;
      const double sv = std::sqrt(sv_peak * sv_peak + sv_speckle * sv_speckle);
      out.sigma_v_px[i] = static_cast<float>(sv);
      out.sigma_z_mm[i] = static_cast<float>(sv * g);
    }
  });
  return out;
}

}  // namespace lts::test
