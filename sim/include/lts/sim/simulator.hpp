#pragma once
// The occlusion-aware scan simulation (paper sections 3-4.6).
//
// Frames: part (CAD) -> table (Placement) -> rig (the frame's motion pose). The BVH is built once,
// in float, in a local frame centred on the table-frame scene; every hit is refined in double
// (DESIGN.md), so results do not depend on where the scene sits.

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <new>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "lts/calc/camera_model.hpp"
#include "lts/sim/mesh.hpp"
#include "lts/sim/scene.hpp"

namespace lts::sim {

// A camera ready to project: intrinsics, pose, ROI.
struct CameraModel {
  std::string name;
  calc::Intrinsics K;  // fx = fy = principal distance / pitch (DESIGN.md "Optics": b for a focused lens)
  double f_mm = 0;
  std::optional<double> focus_mm;  // the focus distance along the optical axis; nullopt: infinity
  double pitch_mm = 0;
  // The aperture (DESIGN.md "Optics"): nullopt, a pinhole (no blur). Else the depth of field for a
  // blur circle of blur_max_px pixels: a point at camera depth Z_c outside [dof_near_mm, dof_far_mm]
  // is out of focus and not measured.
  std::optional<double> f_number;
  double blur_max_px = 1.0;
  double dof_near_mm = 0, dof_far_mm = 0;  // far may be +infinity
  // The blur circle's diameter in pixels of a point on the optical axis at depth z_mm (0 without
  // an aperture); for an untilted sensor that of every point at that depth.
  double blur_px(double z_mm) const;
  // The blur circle's diameter in pixels of the camera-frame point p_cam on the (possibly tilted)
  // sensor (DESIGN.md "Scheimpflug"): the aperture times the defocus along the point's chief ray
  // over its image distance; blur_px(p_cam.z()) without a tilt.
  double blur_px(const Eigen::Vector3d& p_cam) const;
  // The image-side working F-number of a lens of F-number N on this camera (DESIGN.md "The lens'
  // blur in the width"): calc::working_f_number(N, m), m = f / (focus_mm - f) the magnification
  // at its focus distance (the sensor sits at that image distance whatever the point's), m = 0
  // focused at infinity. What sets the diffraction blur on the sensor.
  double working_f_number(double lens_f_number) const;
  // Scheimpflug (DESIGN.md "Optics"): the sensor tilt of CameraSpec::scheimpflug_deg, held in
  // K.tilt (OpenCV tauX = -scheimpflug_deg, tauY = 0); 0: untilted.
  double scheimpflug_deg = 0;
  Eigen::Isometry3d T_cam_from_rig = Eigen::Isometry3d::Identity();
  int roi_first = 0, roi_count = 0;   // rows
  double cos_view_max = 0;            // cos of the largest view angle (0: 90 deg, no limit)
  // A 3D camera's peak-mode step on v, pixels (catalog::Camera::v_step_px): measured v comes in
  // these steps and ps_z is the height of one step. 0: an area camera, v continuous, ps_z per pixel.
  double v_step_px = 0;
  // A colour camera's laser line is sampled by one Bayer channel (calc::line_pitch, DESIGN.md
  // "Colour sensors"): a point every line_pitch_u_px columns (u divisible by it), ps_z the
  // height of line_pitch_v_px rows. 1 x 1 for a mono camera.
  int line_pitch_u_px = 1, line_pitch_v_px = 1;
  // Rolling shutter (DESIGN.md "Rolling shutter"): ROI row r is exposed row_time_s * r after the
  // frame's first row; 0 for a global shutter.
  double row_time_s = 0;
  Eigen::Vector3d centre_rig() const { return T_cam_from_rig.inverse().translation(); }
  bool in_roi(const Eigen::Vector2d& uv) const {
    return K.in_image(uv) && uv.y() >= roi_first - 0.5 && uv.y() < roi_first + roi_count - 0.5;
  }
};

// The laser fan in the rig frame; plane n . x + d = 0 (paper eq. 5, with [A B C] = n, D = d).
struct LaserModel {
  Eigen::Vector3d origin_rig = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R_rig_from_laser = Eigen::Matrix3d::Identity();  // fan in laser X-Z, emits -Z
  double fan_rad = 0;
  int samples = 0;
  double cos_incidence_max = 0;
  Eigen::Vector3d plane_normal() const { return R_rig_from_laser.col(1); }
  double plane_d() const { return -plane_normal().dot(origin_rig); }
  Eigen::Vector3d ray_dir(int i) const;
};

// Place a camera by standoff, tilt and side (DESIGN.md "Units and frames").
Eigen::Isometry3d camera_pose_from_standoff(double standoff_mm, double tilt_deg, int side,
                                            const Eigen::Vector3d& target_rig_mm);
// laser_wavelength_nm picks a colour camera's Bayer channel (0: unknown, calc's default 660 nm).
CameraModel make_camera(const CameraSpec& spec, double laser_wavelength_nm = 0);  // throws InputError for bad values
LaserModel make_laser(const LaserSpec& spec);

// Triangulate pixel (u, v) of `cam` with the laser plane (paper eq. 5 with eqs. 1-4 inverted):
// nullopt when the ray misses the plane (parallel or behind the camera).
std::optional<Eigen::Vector3d> triangulate(const CameraModel& cam, const LaserModel& laser,
                                           const Eigen::Vector2d& uv);

// d(point_rig)/d(u, v) of that triangulation, analytic (columns: per pixel of u, per pixel of v).
std::optional<Eigen::Matrix<double, 3, 2>> triangulation_jacobian(const CameraModel& cam, const LaserModel& laser,
                                                                  const Eigen::Vector2d& uv);

// One frame of the scan: where the table is in the rig.
struct FramePose {
  Eigen::Isometry3d T_rig_from_table = Eigen::Isometry3d::Identity();
  Eigen::Vector3d velocity_rig_mm_s = Eigen::Vector3d::Zero();  // of a table point at the laser
  double time_s = 0;
  int pass = 0;
};

struct Trajectory {
  std::vector<FramePose> frames;
  double cycle_time_s = 0;     // including acceleration and deceleration of each pass
  double frame_spacing_mm = 0; // nominal (first pass), 0 when not linear
};

// Frames of the scene's motion over a part whose placed bounds are `table_bounds`.
Trajectory make_trajectory(const MotionSpec& motion, const Eigen::AlignedBox3d& table_bounds);

// Everything the simulation measures about one ideal (noise-free) scan point: the sensor's
// report (camera, frame, column u, row v) and the true surface point. 56 bytes: a scan writes
// millions of them, and their writing costs more than their computing (docs/BENCHMARKS.md). The
// point in the rig frame is not kept: the sensor's triangulation of uv gives it bit for bit
// (Simulator::measure_range returns it as MeasuredPoint::ideal_rig_mm).
struct Observation {
  int frame = 0;
  int camera = 0;
  int triangle = 0;                                   // part triangle it lies on
  Eigen::Matrix<double, 2, 1, Eigen::DontAlign> uv;   // ideal image coordinates (u on a column centre)
  Eigen::Vector3d ideal_table;                        // triangulated from the ideal (u, v), table frame
};

// Median, 95th percentile and the value at the scan's requirement quantile (ScanOptions::quantile,
// nearest rank; equal to p95 by default) of a per-point quantity. n = 0: nothing measured.
struct Quantiles {
  double median = 0, p95 = 0;
  double at_q = 0;  // at ScanOptions::quantile: what requirements are checked against
  std::size_t n = 0;
};

struct Metrics {
  std::size_t frames = 0, points = 0, rays = 0;
  double coverage_fraction = 0;
  std::vector<std::pair<std::string, double>> coverage_by_group;
  double target_area_mm2 = 0;
  double unreachable_area_mm2 = 0;  // part surface outside the target (see CoverageSpec::target)
  double coverage_radius_mm = 0;
  double quantile = 0.95;           // the statistic of Quantiles::at_q
  // DESIGN.md "Requirements: one meaning each": ps_y is the profile spacing along the scan, the
  // motion between consecutive frames of one pass (speed / profile rate, as vendors define the
  // sensor's Y resolution), per frame pair of the whole trajectory whatever the frame stride;
  // ps_surface the 3D spacing on the surface of one column in consecutive (simulated) frames,
  // about ps_y / cos(slope) on surfaces sloping along the scan.
  Quantiles ps_x_mm, ps_y_mm, ps_z_mm, ps_surface_mm;
  // The physics noise model's per-point sigma of v (px) and of the height (mm) (DESIGN.md "Stripe
  // noise from physics"); n = 0 unless [noise] model = "physics".
  Quantiles sigma_v_px, sigma_z_mm;
  double cycle_time_s = 0;
  double min_clearance_mm = 0;   // +inf encoded as a large number when no housing
  bool collision = false;
  std::size_t occluded_laser = 0;   // laser samples stopped by a fixture
  std::size_t occluded_camera = 0;  // laser hits hidden from a camera by the scene
  std::size_t outside_view = 0;     // laser hits outside a camera's sensor, ROI or view limits
  // Points whose blur circle exceeds the camera's blur_max_px (DESIGN.md "Optics"); only with an
  // aperture modelled (some camera's f_number), which aperture says.
  std::size_t out_of_focus = 0;
  bool aperture = false;
  std::size_t refined_rays = 0;     // of rays: extra laser and shadow rays of the fan's refinement
  // Rolling shutter: the largest shift along the motion of a point's row time from its frame's
  // (speed * row_time * row, DESIGN.md "Rolling shutter"); 0 with global shutters.
  double rolling_skew_max_mm = 0;
  struct Seconds { double load = 0, build = 0, trace = 0, total = 0; } seconds;
};

struct ScanOptions {
  bool coverage = true;           // compute coverage (needs the sampled target)
  bool clearance = true;
  int frame_stride = 1;           // simulate every n-th frame (fidelity trade)
  int samples_override = 0;       // laser samples per frame (0: the laser's own)
  double quantile = 0.95;         // Quantiles::at_q (the requirements' statistic), in (0, 1]
  // Coverage radius for this scan (mm); 0: the simulator's CoverageSpec radius, or when that is 0
  // too, coverage_radius_for(metrics, frame_stride). Lets one Simulator serve scans of different
  // fidelity (a cheap scan's sparser points need a larger radius).
  double coverage_radius_mm = 0;
  // Output reserved per pipeline run (points): the scan's upper bound (one point per column per
  // frame) up to this; a longer scan runs in several, its arrays growing between them.
  std::size_t reserve_points = std::size_t{1} << 26;
  // The scene's noise (not owned; outlives the scan), or nullptr. With model physics the scan
  // computes each point's sigma where the tracer makes the point (ScanResult::sigma_v_px,
  // sigma_z_mm and their quantiles: the values of Simulator::stripe_sigma, bit for bit, without
  // its second pass over the observations), and throws std::invalid_argument as stripe_sigma
  // does on bad physics parameters; any other model, or nullptr: no sigma (no cost).
  const NoiseSpec* physics_noise = nullptr;
  std::function<void(double)> progress;  // fraction of frames traced, from any thread
};

class Simulator;

namespace detail {
struct ScanArrayAccess;  // the scan's writing side (sim/src/scan_storage.hpp)
struct SimulatorState;   // what a Simulator holds (sim/src/simulator_state.hpp)
}  // namespace detail

// A scan's output array: contiguous and read-only, like a const std::vector (size, [], iteration).
// The simulator reserves the scan's upper bound (one point per column per frame) without
// touching it, so only the part written costs memory, and its frames write straight into place.
// Its storage (blocks kept between scans, in 2 MB pages) is private to lts_sim: the members that
// allocate or free are defined in sim/src/scan_storage.cpp, for the element types it
// instantiates (Observation, double).
template <class T>
class ScanArray {
  static_assert(std::is_trivially_destructible_v<T>);  // released without destroying

 public:
  ScanArray() = default;
  ScanArray(const ScanArray& o);
  ScanArray& operator=(const ScanArray& o);
  ScanArray(ScanArray&& o) noexcept { swap(o); }
  ScanArray& operator=(ScanArray&& o) noexcept {
    swap(o);
    return *this;
  }
  ~ScanArray();

  std::size_t size() const noexcept { return size_; }
  bool empty() const noexcept { return size_ == 0; }
  const T& operator[](std::size_t i) const noexcept { return data_[i]; }
  const T* data() const noexcept { return data_; }
  const T* begin() const noexcept { return data_; }
  const T* end() const noexcept { return data_ + size_; }
  const T& front() const noexcept { return data_[0]; }
  const T& back() const noexcept { return data_[size_ - 1]; }

 private:
  friend struct detail::ScanArrayAccess;
  // Capacity for at least n elements, keeping the first size() (uninitialized beyond them).
  void reserve(std::size_t n);
  T* raw() noexcept { return data_; }
  void set_size(std::size_t n) noexcept { size_ = n; }
  void assign(const ScanArray& o);
  void swap(ScanArray& o) noexcept {
    std::swap(data_, o.data_);
    std::swap(size_, o.size_);
    std::swap(capacity_, o.capacity_);
    std::swap(bytes_, o.bytes_);
  }
  void release() noexcept;
  T* data_ = nullptr;
  std::size_t size_ = 0, capacity_ = 0, bytes_ = 0;  // bytes_: the storage block's size
};
extern template class ScanArray<Observation>;
extern template class ScanArray<double>;

struct ScanResult {
  ScanArray<Observation> observations;  // sorted by (frame, camera, u)
  Metrics metrics;
  std::vector<unsigned char> sample_covered;  // per coverage sample (see Simulator::samples())
  // Per observation, the physics noise model's sigma of v (px) and of the height (mm): filled by
  // the scan with ScanOptions::physics_noise or by Simulator::stripe_sigma, empty otherwise.
  std::vector<float> sigma_v_px, sigma_z_mm;
};

// A measured point: what the sensor and the motion system would report with noise.
struct MeasuredPoint {
  Eigen::Vector3d part_mm;       // part frame, mm: the part file in mm times [part] scale
  Eigen::Vector2d uv;            // as reported (v with eq. 7 noise)
  Eigen::Vector3d ideal_rig_mm;  // the noise-free point in the rig frame: the triangulation of the ideal uv
};

struct CoverageSample {
  Eigen::Vector3d table_mm;
  int triangle = 0;
  float area_mm2 = 0;
};

// Default coverage radius: 1.5 x the larger of the median ps_x and the simulated spacing on the
// surface (median ps_surface x frame_stride).
double coverage_radius_for(const Metrics& m, int frame_stride = 1);

class Simulator {
 public:
  // Builds the BVH once for the part and fixtures (in the table frame). threads 0 = all cores.
  Simulator(const Mesh& part_cad, const Placement& placement, const std::vector<Mesh>& fixtures_table,
            const CoverageSpec& coverage, int threads = 0);
  ~Simulator();
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;

  ScanResult scan(const std::vector<CameraModel>& cameras, const LaserModel& laser,
                  const Trajectory& trajectory, const HousingSpec& housing,
                  const ScanOptions& options = {}) const;

  // Noise of eqs. (7) and (11) applied to ideal observations: reuses the traced hits.
  std::vector<MeasuredPoint> measure(const ScanResult& ideal, const std::vector<CameraModel>& cameras,
                                     const LaserModel& laser, const Trajectory& trajectory,
                                     const NoiseSpec& noise, std::uint64_t seed) const;
  // The same for observations [first, last) only, into out[0, last - first): equal to those of
  // measure() (each frame draws from its own stream). first and last must lie on frame starts
  // (or the end); else std::invalid_argument. Lets a writer measure block by block.
  void measure_range(const ScanResult& ideal, const std::vector<CameraModel>& cameras, const LaserModel& laser,
                     const Trajectory& trajectory, const NoiseSpec& noise, std::uint64_t seed, std::size_t first,
                     std::size_t last, MeasuredPoint* out) const;

  // The physics noise model (DESIGN.md "Stripe noise from physics"; noise.model must be physics):
  // per observation of `ideal`, the speckle sigma_z (Dorsch et al. 1994) from lambda, the camera's
  // aperture f / N seen from the point, its own triangulation angle and C, and the peak
  // detector's sigma_v from the line's width on the sensor at the point and the SNR; combined on
  // v (independent) into ideal.sigma_v_px and, times the height per pixel |dZ/dv|, into
  // ideal.sigma_z_mm, with their quantiles in ideal.metrics. measure_range and the Monte Carlo
  // draw each point's v offset from sigma_v_px. Throws std::invalid_argument when the scene's
  // physics parameters do not match the cameras.
  void stripe_sigma(ScanResult& ideal, const std::vector<CameraModel>& cameras, const LaserModel& laser,
                    const Trajectory& trajectory, const NoiseSpec& noise) const;

  const Mesh& part_table() const;          // the placed part
  const Mesh& part_cad() const;
  const Eigen::Isometry3d& T_table_from_part() const;
  double part_scale_mean() const;
  const std::vector<CoverageSample>& samples() const;
  const std::vector<unsigned char>& target_triangles() const;  // 1 where the triangle is a target
  // Target "reachable": the part surface that is no target (mm2, from the samples); else 0.
  double unreachable_area_mm2() const;
  Eigen::AlignedBox3d table_bounds() const;
  double build_seconds() const;

 private:
  using Impl = detail::SimulatorState;
  std::unique_ptr<Impl> impl_;
};

}  // namespace lts::sim

namespace lts::sim {

// A scene's cameras, laser and trajectory, for a simulator already built for its part (the
// trajectory's default start and end come from the placed part's bounds).
struct ScanSetup {
  std::vector<CameraModel> cameras;
  LaserModel laser;
  Trajectory trajectory;
};
ScanSetup scan_setup(const Scene& scene, const Simulator& simulator);

// A scene made ready to scan: meshes loaded (part, fixtures placed in the table frame), the BVH
// built, cameras, laser and trajectory made.
struct PreparedScene {
  std::unique_ptr<Simulator> simulator;
  std::vector<CameraModel> cameras;
  LaserModel laser;
  Trajectory trajectory;
  double load_seconds = 0;
  PartReport part_report;  // the part file's units, up axis and size (cad_import.hpp)
};
PreparedScene prepare_scene(const Scene& scene, int threads = 0);

// R = Rz * Ry * Rx of angles in degrees (rotate about X first): placements, explicit camera poses
// and CSV poses all use it.
Eigen::Matrix3d rotation_xyz_deg(const Eigen::Vector3d& r_deg);

// The table-from-part rigid transform of a placement (rotation then translation; scale apart).
Eigen::Isometry3d placement_transform(const Placement& placement);

}  // namespace lts::sim
