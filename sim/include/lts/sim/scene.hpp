#pragma once
// A scan scene: part, fixtures, laser, cameras, motion, noise, coverage target, housing, features.
// Built in code or read from a TOML scene file (read_scene); lengths in mm, angles in degrees at
// this interface. The keys are documented in README.md ("Scene file").

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "lts/calc/camera_model.hpp"
#include "lts/catalog/catalog.hpp"
#include "lts/sim/cad_import.hpp"

namespace lts::sim {

// Part placement on the scan table: p_table = R(rotate_deg) * (scale * p_part) + translate_mm, with
// R = Rz * Ry * Rx (rotate about X first). scale may be per axis (instance variation, paper 3.3).
struct Placement {
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
  Eigen::Vector3d translate_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d rotate_deg = Eigen::Vector3d::Zero();
};

struct FixtureSpec {
  std::filesystem::path mesh;
  PartUnits units;      // units, up, deflection_mm keys (cad_import.hpp)
  Placement placement;  // in the table frame; fixtures move with the part
};

// The laser fan: origin in the rig frame, fan in the rig X-Z plane emitting towards -Z, the plane
// optionally tilted by tilt_deg about the rig X axis (DESIGN.md frames).
struct LaserSpec {
  std::string catalog_id;  // optional: fan angle from the catalogue
  Eigen::Vector3d origin_mm{0, 0, 300};
  double fan_deg = 30;
  double tilt_deg = 0;
  int samples = 2048;      // rays across the fan per frame
  double incidence_max_deg = 90;  // 90: no limit
  double wavelength_nm = 0;       // from the catalogue laser; 0 unknown (a colour camera assumes 660)
};

struct CameraSpec {
  std::string name;
  std::string camera_id, lens_id;  // catalogue IDs; else the explicit fields below
  int hres = 0, vres = 0;
  double pixel_um = 0;
  double f_mm = 0;
  // Focus (DESIGN.md "Optics"): the focused thin lens' principal distance is f d / (d - f) for the
  // focus distance d = focus_mm along the optical axis; unset: the standoff when placed by standoff,
  // infinity (principal distance f, the pinhole) for an explicit pose.
  std::optional<double> focus_mm;
  // Aperture (DESIGN.md "Optics"): with an F-number, a point whose blur circle exceeds blur_max_px
  // pixels is not measured (out of focus); unset, the aperture is a pinhole and nothing blurs.
  std::optional<double> f_number;
  double blur_max_px = 1.0;
  // Scheimpflug (DESIGN.md "Optics"): the sensor turned by this angle about the camera's x axis
  // (the image rows' direction, along the laser line), the edge of the larger rows towards the
  // lens: OpenCV's tauX = -scheimpflug_deg. For a camera placed by standoff and tilt, lts-calc's
  // scheimpflug_deg = atan(m / tan(tilt)) puts the plane of focus on the laser plane. 0: untilted.
  double scheimpflug_deg = 0;
  // Placement by standoff and tilt (DESIGN.md): the camera centre is standoff_mm from target_mm,
  // its optical axis at tilt_deg from the laser plane, on side "-y" or "+y".
  double standoff_mm = 0;
  double tilt_deg = 0;
  int side = -1;  // -1: "-y", +1: "+y"
  Eigen::Vector3d target_mm = Eigen::Vector3d::Zero();
  // Or an explicit pose: camera centre and R_rig_from_cam = Rz Ry Rx(rotate_deg).
  std::optional<Eigen::Vector3d> position_mm;
  Eigen::Vector3d rotate_deg = Eigen::Vector3d::Zero();
  std::array<int, 2> roi_rows{0, 0};  // [first, count]; count 0 = full sensor
  calc::Distortion distortion;
  double view_max_deg = 90;           // largest angle between surface normal and view ray
  std::optional<catalog::Camera> device;  // the catalogue camera, for its frame-rate limit
  std::optional<catalog::Lens> lens;
  // Rolling shutter's row time, us: the device's row_time_us when its shutter is rolling, or the
  // scene's `row_time_us`; 0 = global shutter.
  std::optional<double> row_time_us;
};

enum class PassKind { linear, rotary };

// One pass of the scan (eq. 6 composed frame after frame). Linear: the laser plane moves over the
// table from start_mm to end_mm along table Y (the part moves along -Y in the rig). Rotary: the
// table turns about axis_dir through axis_point_mm (table frame) from start_deg to end_deg.
struct PassSpec {
  PassKind kind = PassKind::linear;
  double speed = 0;        // mm/s, or deg/s for rotary
  double accel = 0;        // mm/s^2 or deg/s^2; 0 = infinite
  std::optional<double> start, end;  // mm or deg; linear default: the placed part's Y bounds
  Eigen::Vector3d axis_point_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis_dir = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d offset_mm = Eigen::Vector3d::Zero();  // table offset in the rig during the pass
};

// A region of the scan with its own frame rate or trigger spacing (paper Fig. 13).
struct FrameRegion {
  double from = 0, to = 0;  // mm (or deg) along the pass
  double frame_rate_hz = 0;
  double trigger = 0;       // mm (or deg) between frames
};

struct MotionSpec {
  std::vector<PassSpec> passes;   // [motion] keys define the first; [[motion.pass]] more
  double frame_rate_hz = 0;       // one of frame_rate_hz / trigger_mm
  double trigger_mm = 0;
  std::vector<FrameRegion> regions;
  std::filesystem::path poses_csv;  // per-frame absolute poses instead of passes
};

// [noise] model = "physics" (DESIGN.md "Stripe noise from physics"): each point's v noise from
// speckle (Dorsch et al. 1994: lambda, the lens' aperture, the point's own triangulation angle,
// the contrast C) and the peak detector (the line's width on the sensor at that point, the SNR).
// The keys as given are kept for the scene writer; what they resolve to (the laser's and each
// camera's catalogue entries) is filled when the scene is read.
enum class NoiseModelKind { analytic, physics };
struct PhysicsNoiseSpec {
  std::optional<double> wavelength_nm;  // [noise] wavelength_nm; else the [[laser]]'s catalogue entry
  std::optional<double> line_width_mm;  // [noise] line_width_mm (1/e^2 full width); else the laser's
  std::optional<double> f_number;       // [noise] f_number; else each camera lens' working_f_number()
  std::optional<double> snr;            // [noise] snr; else each camera's light budget
  double speckle_contrast = 1.0;        // [noise] speckle_contrast, C in [0, 1]
  std::string peak = "cog";             // [noise] peak: "cog", "gauss" or "zero"
  // Resolved (read_scene, or set in code):
  double wavelength_used_nm = 0;
  double line_width_used_mm = 0;        // at the laser's working distance
  std::vector<std::pair<double, double>> line_width_vs_distance;  // the laser's table, when any
  struct PerCamera {
    double f_mm = 0, f_number = 0, snr = 0;
    // the shot noise's share of the peak pixel's noise variance (calc::PeakNoise): the light
    // budget's when the snr is, 0 (white noise) when [noise] snr gives it
    double shot_fraction = 0;
  };
  std::vector<PerCamera> cameras;       // one per [[camera]], in order
};

struct NoiseSpec {
  NoiseModelKind model = NoiseModelKind::analytic;
  PhysicsNoiseSpec physics;                                // model == physics only
  double laser_sigma_px = 0;                               // eq. (7), per point, on v
  Eigen::Vector3d position_sigma_mm = Eigen::Vector3d::Zero();  // eq. (11), per frame
  Eigen::Vector3d position_mu_mm = Eigen::Vector3d::Zero();
  double sync_jitter_us = 0;   // trigger desynchronisation, per frame, along the motion
  std::uint64_t seed = 1;
  bool any() const;
};

// How [stripe] speckle = true draws the speckle ([stripe] speckle_model; DESIGN.md "Speckle
// simulation"): "2d", one 2D screen per strip of neighbouring columns of a frame
// (lts/calc/speckle_2d.hpp; the speckle's size along the line as the circular pupil makes it,
// neighbouring columns correlated), or "1d", one independent 1D screen per column
// (lts/calc/speckle.hpp; the earlier model, kept for comparison).
enum class SpeckleModel { screen_2d, column_1d };

// [stripe]: the stripe image of lts-sim --peaks (lts/sim/stripe_image.hpp; DESIGN.md "Stripe image
// and peak detectors"), overriding the catalogue's values and the documented defaults; 0 = not set.
struct StripeSceneSpec {
  double line_width_mm = 0;   // the sheet's 1/e^2 full width, at every range
  double power_mw = 0;
  double wavelength_nm = 0;
  double reflectance = 0;     // (0, 1]
  double f_number = 0;        // every camera's
  double exposure_us = 0;
  double peak_electrons = 0;  // the line's peak, instead of the light budget
  double full_well_e = 0;
  double read_noise_e = -1;   // -1 = not set (0 is a valid value)
  int bit_depth = 0;
  bool speckle = false;       // multiply each column's profile by a simulated speckle pattern
  SpeckleModel speckle_model = SpeckleModel::screen_2d;  // speckle_model: "2d" (default) or "1d"
  bool speckle_exact_grid = false;                       // speckle_grid: "coarse" (default) or "exact"
  bool any() const;
};

// The coverage target (DESIGN.md "Requirements: one meaning each"): "reachable", the surface a
// sensor can reach: a surface sample the laser reaches from above (its normal within
// incidence_max_deg of +Z, strictly, and the ray towards +Z leaving the part) and from which some
// direction within cone_deg of +Z (the sensor's view cone) and within view_max_deg of the normal
// leaves the part unobstructed (ray casting; fixtures do not obstruct); internal faces of an
// assembly are so no target. "up": normals within 80 deg of +Z; "all"; "groups": named groups.
struct CoverageSpec {
  std::string target = "up";          // "reachable", "all", "up", or "groups" (group names)
  std::vector<std::string> groups;
  double cone_deg = 90;               // reachable: the view cone's half-angle about +Z
  double view_max_deg = 90;           // reachable: largest angle of a view direction to the normal
  double incidence_max_deg = 90;      // reachable: largest angle of the laser (+Z) to the normal
  double radius_mm = 0;               // 0: 1.5 x max(median ps_x, median ps_surface)
  double samples_per_mm2 = 0;         // 0: chosen from the radius (>= 4 per radius disc)
};

struct HousingSpec {
  Eigen::Vector3d size_mm = Eigen::Vector3d::Zero();  // box per device (0: no collision model)
  double clearance_mm = 0;
};

// A [[feature]] table. The kinds and what each needs are lts_uncertainty's (its table of feature
// kinds, uncertainty/src/kinds.cpp); it checks `kind` and `group2` against that table with
// uncertainty::check_features, which names the lines below.
struct FeatureSpec {
  std::string name;
  std::string kind;       // "flatness", "plane", "step", "bore", ... (lts_uncertainty's table)
  std::string group, group2;
  double tolerance_mm = 0;
  double nominal_mm = 0;  // step height / bore diameter nominal (0: from CAD)
  int line = 0;           // the [[feature]] table's line in the scene file (0: built in code)
  int kind_line = 0;      // the line of its `kind` key (0: absent or built in code)
};

struct InstanceVariation {  // paper 3.3, drawn once per Monte Carlo trial
  double scale_sigma = 0;   // relative
  Eigen::Vector3d translate_sigma_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d rotate_sigma_deg = Eigen::Vector3d::Zero();
  bool any() const;
};

// What the design must reach ([requirements]); 0 = not required.
// DESIGN.md "Requirements: one meaning each": px, py, pz and ps_surface are checked against the
// `quantile` (default p95) of the measured ps_x, ps_y, ps_z and ps_surface.
struct RequirementsSpec {
  double px_mm = 0, py_mm = 0, pz_mm = 0;
  double ps_surface_mm = 0; // 3D spacing on the surface along the scan
  double coverage = 0;      // fraction of the target
  double cycle_time_s = 0;  // longest acceptable
  double quantile = 0.95;   // the statistic of the resolution checks
};

struct Scene {
  std::filesystem::path file;  // where it was read from (empty when built in code)
  std::filesystem::path part_mesh;
  PartUnits part_units;  // [part] units, up, deflection_mm (cad_import.hpp): file -> part frame (mm, Z-up)
  Placement part;
  std::vector<FixtureSpec> fixtures;
  LaserSpec laser;
  std::vector<CameraSpec> cameras;
  MotionSpec motion;
  NoiseSpec noise;
  StripeSceneSpec stripe;
  CoverageSpec coverage;
  HousingSpec housing;
  std::vector<FeatureSpec> features;
  InstanceVariation instance;
  std::vector<int> image_frames;  // [output] images: frames to render as PNG
  RequirementsSpec requirements;
};

// Reads a TOML scene; relative paths resolve against the scene file's folder; catalogue IDs are
// resolved against `devices` (filling hres, vres, pixel_um, f_mm, fan_deg). Throws InputError
// naming file:line for unknown keys, wrong types, out-of-range values, unknown IDs.
Scene read_scene(const std::filesystem::path& path, const catalog::Catalog& devices);
Scene parse_scene(const std::string& text, const std::filesystem::path& path_for_messages,
                  const catalog::Catalog& devices);

// The scene as a TOML scene file that read_scene reads back to the same scene (the keys of
// README.md "Scene file"; catalogue IDs where the scene has them, else the explicit fields).
// Paths are written as given (make them relative to where the file will live first).
std::string scene_to_toml(const Scene& scene);

}  // namespace lts::sim
