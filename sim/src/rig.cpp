// Cameras, the laser fan, triangulation and the scan trajectory.
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include <fmt/format.h>
#include <Eigen/LU>

#include "lts/calc/sensor.hpp"
#include "lts/calc/optics.hpp"
#include "lts/sim/simulator.hpp"
#include "triangulation.hpp"

namespace lts::sim {

namespace {
constexpr double kDeg = M_PI / 180.0;

}  // namespace

Eigen::Vector3d LaserModel::ray_dir(int i) const {
  const double theta = samples > 1 ? -0.5 * fan_rad + fan_rad * i / (samples - 1) : 0.0;
  return R_rig_from_laser * Eigen::Vector3d(std::sin(theta), 0.0, -std::cos(theta));
}

// DESIGN.md: the camera centre sits at standoff d from the working point, its optical axis at tilt
// beta from the laser plane (rig Y = 0), on side -y or +y; columns run along rig X, rows across.
// For side -y: z_cam = (0, sin b, -cos b), x_cam = (1, 0, 0), y_cam = z x x = (0, -cos b, -sin b):
// image "down" is towards lower rig Z, so a higher point images at a smaller v. Side +y is that
// camera turned 180 deg about rig Z (x_cam = -rig X).
Eigen::Isometry3d camera_pose_from_standoff(double standoff_mm, double tilt_deg, int side,
                                            const Eigen::Vector3d& target_rig_mm) {
  const double b = tilt_deg * kDeg;
  const double sy = side < 0 ? -1.0 : 1.0;
  const Eigen::Vector3d centre = target_rig_mm + standoff_mm * Eigen::Vector3d(0, sy * std::sin(b), std::cos(b));
  const Eigen::Vector3d z = (target_rig_mm - centre).normalized();
  const Eigen::Vector3d x = side < 0 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d(-1, 0, 0);
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R_rig_from_cam;
  R_rig_from_cam << x, y, z;
  Eigen::Isometry3d T_cam_from_rig = Eigen::Isometry3d::Identity();
  T_cam_from_rig.linear() = R_rig_from_cam.transpose();
  T_cam_from_rig.translation() = -(R_rig_from_cam.transpose() * centre);
  return T_cam_from_rig;
}

CameraModel make_camera(const CameraSpec& spec, double laser_wavelength_nm) {
  if (spec.hres < 1 || spec.vres < 1 || !(spec.pixel_um > 0) || !(spec.f_mm > 0))
    throw InputError(fmt::format("camera '{}': hres, vres, pixel_um and f_mm must be positive", spec.name));
  CameraModel cam;
  cam.name = spec.name;
  cam.f_mm = spec.f_mm;
  // DESIGN.md "Optics": focused at focus_mm, else at the standoff (infinity for an explicit pose);
  // the principal distance is the thin lens' image distance b = f d / (d - f).
  cam.focus_mm = spec.focus_mm;
  if (!cam.focus_mm && !spec.position_mm) cam.focus_mm = spec.standoff_mm;
  double principal_mm = spec.f_mm;
  if (cam.focus_mm) {
    if (!(*cam.focus_mm > spec.f_mm))
      throw InputError(fmt::format("camera '{}': the focus distance {} mm ({}) must exceed f_mm {}: a thin lens "
                                   "focuses only a target farther than f", spec.name, *cam.focus_mm,
                                   spec.focus_mm ? "focus_mm" : "the standoff", spec.f_mm));
    principal_mm = calc::image_distance_mm(spec.f_mm, *cam.focus_mm);
  }
  cam.K = calc::Intrinsics::centred(spec.hres, spec.vres, principal_mm, spec.pixel_um);
  cam.pitch_mm = spec.pixel_um * 1e-3;
  if (spec.f_number) {
    if (!(*spec.f_number > 0) || !(spec.blur_max_px > 0))
      throw InputError(fmt::format("camera '{}': f_number and blur_max_px must be positive", spec.name));
    cam.f_number = spec.f_number;
    cam.blur_max_px = spec.blur_max_px;
    const double c_mm = spec.blur_max_px * cam.pitch_mm;
    if (cam.focus_mm) {
      cam.dof_near_mm = calc::dof_near_mm(*cam.focus_mm, spec.f_mm, *spec.f_number, c_mm);
      cam.dof_far_mm = calc::dof_far_mm(*cam.focus_mm, spec.f_mm, *spec.f_number, c_mm);
    } else {  // focused at infinity: blur f^2 / (N z) (optics.hpp with d -> infinity)
      cam.dof_near_mm = spec.f_mm * spec.f_mm / (*spec.f_number * c_mm);
      cam.dof_far_mm = std::numeric_limits<double>::infinity();
    }
  }
  cam.K.distortion = spec.distortion;
  // Scheimpflug: the sensor turned about the camera's x axis (DESIGN.md "Optics"); OpenCV's tauX.
  if (!(std::abs(spec.scheimpflug_deg) <= 80))
    throw InputError(fmt::format("camera '{}': scheimpflug_deg must lie within -80 to 80 deg", spec.name));
  cam.scheimpflug_deg = spec.scheimpflug_deg;
  if (spec.scheimpflug_deg != 0) cam.K.tilt = calc::SensorTilt::from_tau(-spec.scheimpflug_deg * kDeg, 0.0);
  if (spec.position_mm) {
    const Eigen::Matrix3d R_rig_from_cam = rotation_xyz_deg(spec.rotate_deg);
    cam.T_cam_from_rig.linear() = R_rig_from_cam.transpose();
    cam.T_cam_from_rig.translation() = -(R_rig_from_cam.transpose() * *spec.position_mm);
  } else {
    if (!(spec.standoff_mm > 0) || !(spec.tilt_deg > 0 && spec.tilt_deg < 90))
      throw InputError(fmt::format("camera '{}': standoff_mm must be > 0 and 0 < tilt_deg < 90",
                                   spec.name));
    cam.T_cam_from_rig = camera_pose_from_standoff(spec.standoff_mm, spec.tilt_deg, spec.side, spec.target_mm);
  }
  cam.roi_first = spec.roi_rows[1] > 0 ? spec.roi_rows[0] : 0;
  cam.roi_count = spec.roi_rows[1] > 0 ? spec.roi_rows[1] : spec.vres;
  if (spec.device) cam.v_step_px = spec.device->v_step_px();
  // Colour: the Bayer channel that passes the laser's wavelength (calc/sensor.hpp).
  if (spec.device && spec.device->colour != catalog::Colour::mono) {
    const calc::LinePitch p = calc::line_pitch(
        true, laser_wavelength_nm > 0 ? laser_wavelength_nm : calc::kDefaultLaserWavelengthNm);
    cam.line_pitch_u_px = p.u_px;
    cam.line_pitch_v_px = p.v_px;
  }
  // Rolling shutter: the scene's row time, else the device's (catalog::Camera::row_time_us).
  if (spec.row_time_us) cam.row_time_s = *spec.row_time_us * 1e-6;
  else if (spec.device && spec.device->shutter == catalog::Shutter::rolling) cam.row_time_s = spec.device->row_time_us * 1e-6;
  if (!(cam.row_time_s >= 0 && std::isfinite(cam.row_time_s)))
    throw InputError(fmt::format("camera '{}': row_time_us must be >= 0", spec.name));
  if (cam.roi_first < 0 || cam.roi_first + cam.roi_count > spec.vres)
    throw InputError(fmt::format("camera '{}': roi_rows [{}, {}] outside the sensor's {} rows", spec.name,
                                 cam.roi_first, cam.roi_count, spec.vres));
  cam.cos_view_max = spec.view_max_deg >= 90 ? 0.0 : std::cos(spec.view_max_deg * kDeg);
  return cam;
}

double CameraModel::blur_px(double z_mm) const {
  if (!f_number) return 0.0;
  const double c_mm = focus_mm ? calc::blur_circle_mm(z_mm, *focus_mm, f_mm, *f_number)
                               : f_mm * f_mm / (*f_number * z_mm);
  return c_mm / pitch_mm;
}

double CameraModel::working_f_number(double lens_f_number) const {
  return calc::working_f_number(lens_f_number, focus_mm ? calc::magnification(f_mm, *focus_mm) : 0.0);
}

// DESIGN.md "Scheimpflug": the point's sharp image lies on its chief ray (through the lens centre)
// at lambda' = b(z) / z = f / (z - f) times the point (thin lens, z its depth along the axis), the
// sensor at lambda_s = b n_z / (n . p) (b the principal distance, n the sensor's normal); the
// cone from the aperture (diameter f / N) to the sharp image is, at the sensor, f / N times
// |lambda' - lambda_s| / lambda' wide (similar triangles, measured parallel to the lens; Smith,
// Modern Optical Engineering, 6.8). Untilted (n = e_z) that is calc::blur_circle_mm.
double CameraModel::blur_px(const Eigen::Vector3d& p_cam) const {
  if (!K.tilt.on) return blur_px(p_cam.z());
  if (!f_number) return 0.0;
  const double z = p_cam.z();
  if (!(z > f_mm)) return std::numeric_limits<double>::infinity();
  const double b = K.fx_px * pitch_mm;  // the principal distance
  const Eigen::Vector3d n = K.tilt.normal();
  const double den = n.dot(p_cam);
  if (!(den > 0)) return std::numeric_limits<double>::infinity();
  const double lambda_sharp = f_mm / (z - f_mm), lambda_sensor = b * n.z() / den;
  return f_mm / *f_number * std::abs(1.0 - lambda_sensor / lambda_sharp) / pitch_mm;
}

LaserModel make_laser(const LaserSpec& spec) {
  if (!(spec.fan_deg > 0 && spec.fan_deg < 180) || spec.samples < 2)
    throw InputError("laser: fan_deg must be in (0, 180) and samples >= 2");
  LaserModel l;
  l.origin_rig = spec.origin_mm;
  l.R_rig_from_laser = Eigen::AngleAxisd(spec.tilt_deg * kDeg, Eigen::Vector3d::UnitX()).toRotationMatrix();
  l.fan_rad = spec.fan_deg * kDeg;
  l.samples = spec.samples;
  l.cos_incidence_max = spec.incidence_max_deg >= 90 ? 0.0 : std::cos(spec.incidence_max_deg * kDeg);
  return l;
}

// The sensor's triangulation (paper eq. 5 with eqs. 1-4 inverted): detail::Triangulator.
std::optional<Eigen::Vector3d> triangulate(const CameraModel& cam, const LaserModel& laser,
                                           const Eigen::Vector2d& uv) {
  return detail::Triangulator(cam, laser).point(uv.x(), uv.y());
}

std::optional<Eigen::Matrix<double, 3, 2>> triangulation_jacobian(const CameraModel& cam, const LaserModel& laser,
                                                                  const Eigen::Vector2d& uv) {
  return detail::Triangulator(cam, laser).jacobian(uv.x(), uv.y());
}

namespace {

// Time to travel L at cruise speed v with acceleration a from rest to rest (trapezoid, or a
// triangle when L is too short to reach v). Frames are taken at constant speed, so the run-up
// and the stop (v^2 / 2a each) lie outside the measured span: t = L/v + 2 v/a... for the measured
// span L at constant speed plus a ramp of v/a at each end.
double pass_time(double L, double v, double a) {
  if (!(a > 0)) return L / v;
  return L / v + 2.0 * v / a;
}

// Positions along [start, end] at which frames are taken: spacing from the frame rate (speed /
// rate) or the trigger spacing, overridden within regions.
std::vector<double> frame_positions(double start, double end, double base_spacing,
                                    const std::vector<FrameRegion>& regions, double speed) {
  std::vector<double> pos;
  double s = start;
  const double eps = 1e-9 * std::max(1.0, std::abs(end - start));
  while (s <= end + eps) {
    pos.push_back(std::min(s, end));
    double step = base_spacing;
    for (const auto& r : regions)
      if (s >= r.from && s < r.to) step = r.trigger > 0 ? r.trigger : speed / r.frame_rate_hz;
    s += step;
    if (pos.size() > 5'000'000) throw InputError("motion: more than 5 million frames; check the frame spacing");
  }
  return pos;
}

}  // namespace

Trajectory make_trajectory(const MotionSpec& motion, const Eigen::AlignedBox3d& table_bounds) {
  Trajectory traj;
  if (!motion.poses_csv.empty()) {
    // One absolute pose per line: x_mm, y_mm, z_mm, rx_deg, ry_deg, rz_deg (T_rig_from_table, as a
    // robot program exports it), optionally preceded by time_s. '#' starts a comment.
    if (std::error_code ec; std::filesystem::exists(motion.poses_csv, ec) &&
                            !std::filesystem::is_regular_file(motion.poses_csv, ec))  // a FIFO would block
      throw InputError(fmt::format("{}: not a regular file (a FIFO, device or folder)", motion.poses_csv.string()));
    std::ifstream in(motion.poses_csv);
    if (!in) throw InputError(fmt::format("{}: cannot open the poses file", motion.poses_csv.string()));
    std::string line;
    int lineno = 0;
    double t = 0;
    while (std::getline(in, line)) {
      ++lineno;
      if (auto h = line.find('#'); h != std::string::npos) line.resize(h);
      if (line.find_first_not_of(" \t\r,") == std::string::npos) continue;
      for (char& ch : line) if (ch == ',' || ch == ';') ch = ' ';
      std::istringstream ss(line);
      std::vector<double> v;
      std::string tok;
      while (ss >> tok) {
        try {
          std::size_t used = 0;
          v.push_back(std::stod(tok, &used));
          if (used != tok.size()) throw std::invalid_argument(tok);
        } catch (const std::exception&) {
          if (traj.frames.empty() && v.empty()) { v.clear(); break; }  // a header line
          throw InputError(fmt::format("{}:{}: '{}' is not a number", motion.poses_csv.string(), lineno, tok));
        }
      }
      if (v.empty()) continue;
      if (v.size() != 6 && v.size() != 7)
        throw InputError(fmt::format("{}:{}: expected 6 values (x y z rx ry rz) or 7 (t first), got {}",
                                     motion.poses_csv.string(), lineno, v.size()));
      for (double x : v)
        if (!std::isfinite(x))
          throw InputError(fmt::format("{}:{}: values must be finite", motion.poses_csv.string(), lineno));
      const std::size_t o = v.size() == 7 ? 1 : 0;
      FramePose f;
      f.T_rig_from_table.linear() = rotation_xyz_deg({v[o + 3], v[o + 4], v[o + 5]});
      f.T_rig_from_table.translation() = Eigen::Vector3d(v[o], v[o + 1], v[o + 2]);
      if (o) t = v[0];
      else t = motion.frame_rate_hz > 0 ? traj.frames.size() / motion.frame_rate_hz : 0.0;
      f.time_s = t;
      traj.frames.push_back(f);
    }
    if (traj.frames.empty())
      throw InputError(fmt::format("{}: no poses", motion.poses_csv.string()));
    for (std::size_t i = 1; i < traj.frames.size(); ++i) {
      const double dt = traj.frames[i].time_s - traj.frames[i - 1].time_s;
      if (dt > 0)
        traj.frames[i].velocity_rig_mm_s = (traj.frames[i].T_rig_from_table.translation() -
                                            traj.frames[i - 1].T_rig_from_table.translation()) / dt;
    }
    if (traj.frames.size() > 1) traj.frames[0].velocity_rig_mm_s = traj.frames[1].velocity_rig_mm_s;
    traj.cycle_time_s = traj.frames.back().time_s - traj.frames.front().time_s;
    return traj;
  }

  double t0 = 0;
  for (std::size_t p = 0; p < motion.passes.size(); ++p) {
    const PassSpec& pass = motion.passes[p];
    if (!(pass.speed > 0)) throw InputError("motion: speed must be > 0");
    if (pass.kind == PassKind::linear) {
      const double start = pass.start.value_or(table_bounds.min().y());
      const double end = pass.end.value_or(table_bounds.max().y());
      const double spacing = motion.trigger_mm > 0 ? motion.trigger_mm : pass.speed / motion.frame_rate_hz;
      if (p == 0) traj.frame_spacing_mm = spacing;
      // eq. (6): each frame applies the incremental translation (0, -spacing, 0) to the table;
      // composed i times that is the closed form below, without accumulated rounding.
      for (double s : frame_positions(start, end, spacing, motion.regions, pass.speed)) {
        FramePose f;
        f.T_rig_from_table.translation() = Eigen::Vector3d(0, -s, 0) + pass.offset_mm;
        f.velocity_rig_mm_s = Eigen::Vector3d(0, -pass.speed, 0);
        f.time_s = t0 + (pass.accel > 0 ? pass.speed / pass.accel : 0.0) + (s - start) / pass.speed;
        f.pass = static_cast<int>(p);
        traj.frames.push_back(f);
      }
      t0 += pass_time(end - start, pass.speed, pass.accel);
    } else {
      const double start = *pass.start, end = *pass.end;
      const double spacing = motion.trigger_mm > 0 ? motion.trigger_mm : pass.speed / motion.frame_rate_hz;
      for (double a : frame_positions(start, end, spacing, motion.regions, pass.speed)) {
        FramePose f;
        // eq. (6) with the incremental rotation about the axis through axis_point_mm.
        Eigen::Isometry3d R = Eigen::Isometry3d::Identity();
        R.translate(pass.axis_point_mm);
        R.rotate(Eigen::AngleAxisd(a * kDeg, pass.axis_dir));
        R.translate(-pass.axis_point_mm);
        f.T_rig_from_table = Eigen::Translation3d(pass.offset_mm) * R;
        // Velocity of the table point under the laser origin's foot (rig origin): w x r.
        const Eigen::Vector3d w = pass.axis_dir * pass.speed * kDeg;
        f.velocity_rig_mm_s = w.cross(Eigen::Vector3d::Zero() - (pass.offset_mm + pass.axis_point_mm));
        f.time_s = t0 + (pass.accel > 0 ? pass.speed / pass.accel : 0.0) + (a - start) / pass.speed;
        f.pass = static_cast<int>(p);
        traj.frames.push_back(f);
      }
      t0 += pass_time(end - start, pass.speed, pass.accel);
    }
  }
  traj.cycle_time_s = t0;
  return traj;
}

}  // namespace lts::sim
