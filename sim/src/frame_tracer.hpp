#pragma once
// The per-frame tracer of a scan (private to lts_sim): one frame's laser fan, its refinement, the
// shadow rays to each camera, one point per image column and its triangulation. The loop over
// frames is the pipeline's (scan_pipeline.hpp); the tracer only knows one frame at a time.
#include <cstddef>
#include <limits>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "lts/sim/simulator.hpp"
#include "point_sigma.hpp"
#include "scan_storage.hpp"
#include "simulator_state.hpp"
#include "triangulation.hpp"

namespace lts::sim::detail {

// A laser ray's hit, refined in double (table frame).
struct Hit {
  bool on_part = false;
  int triangle = -1;
  Eigen::Vector3d table = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // table frame, outward
  double t = 0;
  double cos_incidence = 0;  // |ray . normal|
};

// A hit as one camera sees it.
struct CamSample {
  Eigen::Vector2d uv;
  double depth = 0;
  double dist = 0;  // hit to camera centre (the shadow ray's length)
};

// A column's best crossing so far (nearest the camera).
struct Candidate {
  double depth = std::numeric_limits<double>::infinity();
  double v = 0;
  int triangle = -1;
};

// A point of the fan for the pair rule: hit index (a fan sample's, or samples + k for the k-th
// refined ray), its image, visibility and fan parameter (the sample index, fractional between).
struct FanPoint {
  int hit = 0;
  CamSample cs{Eigen::Vector2d::Zero()};
  bool visible = false;
  double s = 0;
};
struct Split {  // a pair to split at the next level of the fan's refinement
  FanPoint a, b;
  int depth = 0;
};
struct Extra {  // a refined ray's hit and fan point
  Hit h;
  FanPoint pt;
};

// One thread's working memory, reused frame after frame (sized by samples and columns).
struct FrameScratch {
  std::vector<Hit> hits;
  std::vector<CamSample> cs;
  std::vector<unsigned char> visible;  // per sample: projected near the ROI and not occluded
  std::vector<Candidate> best;
  std::vector<int> pending;
  std::vector<Eigen::Vector3d> rig;  // one camera's points of the frame in the rig frame (for ps_x)
  std::vector<double> dz_dv;         // their heights per pixel of v (for the physics sigma)
  std::vector<Eigen::Vector3d> cam;  // and their points in the camera frame (for the physics sigma)
  std::vector<PointSigma::Terms> terms;  // and their physics sigma's terms
  std::vector<Extra> extra;          // the fan's refinement: its rays' hits (one camera)
  std::vector<Split> level, splits;  // the pairs to split at the next level, and at this one
};

class FrameTracer {
 public:
  // The scan's constants: cameras, the laser with `samples` fan samples, and the simulated frames
  // (frame_ids: indices into trajectory.frames); sigma, when not null, the physics noise model's
  // per-point sigma. Keeps references to all but the laser.
  FrameTracer(const SimulatorState& m, const std::vector<CameraModel>& cameras, const LaserModel& laser,
              int samples, const Trajectory& trajectory, const std::vector<int>& frame_ids,
              const PointSigma* sigma = nullptr);

  // Traces simulated frame t.fi into t: laser fan, per camera visibility, projection, one point
  // per column, triangulation, the per-point ps_x / ps_z values and, with a PointSigma, each
  // point's sigma_v / sigma_z (t.sv, t.sz). Thread-safe (s per thread).
  void trace(FrameToken& t, FrameScratch& s) const;

  std::size_t columns() const { return columns_; }  // an upper bound on the points of one frame
  const std::vector<Eigen::Vector3d>& camera_centres_rig() const { return cam_centres_; }

 private:
  struct Frame;   // one frame's pose and the laser in the table frame
  struct View;    // one camera in one frame
  class Columns;  // one camera's per-column winners

  void trace_fan(const Frame& f, FrameToken& t, FrameScratch& s) const;
  void select_visible(const View& v, FrameToken& t, FrameScratch& s) const;
  void draw_line(const Frame& f, const View& v, FrameToken& t, FrameScratch& s, Columns& cols) const;
  void trace_splits(const Frame& f, const View& v, FrameToken& t, FrameScratch& s) const;
  void emit_points(const Frame& f, const View& v, FrameToken& t, FrameScratch& s, const Columns& cols) const;

  // The classes of a laser ray's first hit.
  enum class LaserHit { missed, fixture, back_face, too_oblique, on_part };
  LaserHit refine_hit(unsigned geom_id, unsigned prim_id, const Eigen::Vector3d& d, const Eigen::Vector3d& origin_table,
                      Hit& h) const;
  template <class Dir, class OnHit>
  void laser_rays(const Frame& f, std::size_t n, const Dir& dir, const OnHit& on_hit) const;
  template <class Point, class OnOccluded>
  void shadow_rays(const View& v, const std::vector<int>& pending, const Point& point, const OnOccluded& occluded) const;

  const SimulatorState& m_;
  const std::vector<CameraModel>& cameras_;
  LaserModel fan_;
  int samples_;
  const Trajectory& trajectory_;
  const std::vector<int>& frame_ids_;
  const PointSigma* sigma_;
  std::vector<Eigen::Vector3d> dirs_rig_;  // the fan's ray directions
  double dtheta_;                          // the angle between neighbouring fan rays
  std::vector<Eigen::Vector3d> cam_centres_;
  std::vector<Triangulator> triangulators_;
  std::size_t columns_ = 0;
};

}  // namespace lts::sim::detail
