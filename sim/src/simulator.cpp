// The Simulator: built once per part and fixtures (the BVH, the coverage target), then any number
// of scans. A scan is a sequence of named stages (docs/DESIGN.md "Scan simulation"): the pipeline
// over frames (scan_pipeline.cpp) runs the per-frame tracer (frame_tracer.cpp) and appends each
// frame to the output storage (scan_storage.cpp); then resolution (resolution.cpp), coverage
// (coverage.cpp) and clearance (clearance.cpp). Measurement (noise on the ideal points) is
// measure_range below.
#include "lts/sim/simulator.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <stdexcept>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "clearance.hpp"
#include "coverage.hpp"
#include "embree_scene.hpp"
#include "frame_tracer.hpp"
#include "lts/sim/noise.hpp"
#include "resolution.hpp"
#include "rng.hpp"
#include "scan_pipeline.hpp"
#include "scan_storage.hpp"
#include "simulator_state.hpp"
#include "triangulation.hpp"

namespace lts::sim {

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

Simulator::Simulator(const Mesh& part_cad, const Placement& placement, const std::vector<Mesh>& fixtures_table,
                     const CoverageSpec& coverage, int threads)
    : impl_(std::make_unique<Impl>()) {
  const auto t0 = std::chrono::steady_clock::now();
  Impl& m = *impl_;
  m.part_cad = part_cad;
  m.scale = placement.scale;
  m.T_table_from_part = placement_transform(placement);
  m.part_table = part_cad;
  for (auto& v : m.part_table.vertices_mm) v = m.T_table_from_part * placement.scale.cwiseProduct(v);
  m.normals.resize(m.part_table.triangles.size());
  for (std::size_t t = 0; t < m.normals.size(); ++t) m.normals[t] = m.part_table.triangle_normal(static_cast<int>(t));
  m.fixtures = fixtures_table;
  m.radius_mm = coverage.radius_mm;

  Eigen::AlignedBox3d box = m.part_table.bounds();
  for (const auto& f : m.fixtures) box.extend(f.bounds());
  m.centre = box.center();
  // DESIGN.md: shadow rays start well above float rounding at the scene's scale (1e-3 mm at 200 mm).
  m.eps_mm = std::max(1e-9, 5e-6 * box.diagonal().norm());

  m.embree = std::make_unique<detail::EmbreeScene>(threads);
  auto to_local = [&](const Mesh& mesh) {
    std::vector<Eigen::Vector3f> v(mesh.vertices_mm.size());
    for (std::size_t i = 0; i < v.size(); ++i) v[i] = (mesh.vertices_mm[i] - m.centre).cast<float>();
    return v;
  };
  m.part_geom = m.embree->add_mesh(to_local(m.part_table), m.part_table.triangles);
  for (const auto& f : m.fixtures) m.embree->add_mesh(to_local(f), f.triangles);
  m.embree->commit();
  m.clusters.push_back(detail::VertexClusters(m.part_table.vertices_mm));
  for (const auto& f : m.fixtures) m.clusters.push_back(detail::VertexClusters(f.vertices_mm));

  // Coverage target triangles and area-uniform surface samples on them.
  detail::build_coverage_target(m, coverage);
  m.build_seconds = seconds_since(t0);
}

Simulator::~Simulator() = default;

const Mesh& Simulator::part_table() const { return impl_->part_table; }
const Mesh& Simulator::part_cad() const { return impl_->part_cad; }
const Eigen::Isometry3d& Simulator::T_table_from_part() const { return impl_->T_table_from_part; }
double Simulator::part_scale_mean() const { return impl_->scale.mean(); }
const std::vector<CoverageSample>& Simulator::samples() const { return impl_->samples; }
const std::vector<unsigned char>& Simulator::target_triangles() const { return impl_->target; }
double Simulator::unreachable_area_mm2() const { return impl_->unreachable_area_mm2; }
double Simulator::build_seconds() const { return impl_->build_seconds; }
Eigen::AlignedBox3d Simulator::table_bounds() const { return impl_->part_table.bounds(); }

// The scan's stages in order; each stage's file says what it does.
ScanResult Simulator::scan(const std::vector<CameraModel>& cameras, const LaserModel& laser,
                           const Trajectory& trajectory, const HousingSpec& housing,
                           const ScanOptions& options) const {
  const auto t_start = std::chrono::steady_clock::now();
  const Impl& m = *impl_;
  ScanResult result;
  const int stride = std::max(1, options.frame_stride);
  const int samples = options.samples_override > 0 ? options.samples_override : laser.samples;
  std::vector<int> frame_ids;
  for (std::size_t f = 0; f < trajectory.frames.size(); f += stride) frame_ids.push_back(static_cast<int>(f));
  const std::size_t n_frames = frame_ids.size();

  // Tracing: the pipeline over frames, the tracer for each, the storage they are appended to.
  // The physics noise model's per-point sigma, computed where each point is made (its checks
  // before any tracing).
  std::optional<detail::PointSigma> sigma;
  if (options.physics_noise && options.physics_noise->model == NoiseModelKind::physics)
    sigma.emplace(cameras, laser, *options.physics_noise, m.normals);
  const detail::FrameTracer tracer(m, cameras, laser, samples, trajectory, frame_ids, sigma ? &*sigma : nullptr);
  detail::ScanOutput out(result, n_frames, sigma.has_value());
  detail::run_frame_pipeline(tracer, n_frames, m.embree->threads(), options, out);
  if (sigma) detail::stripe_sigma_quantiles(result);
  Metrics& mt = result.metrics;
  mt.frames = n_frames;
  mt.points = result.observations.size();
  mt.cycle_time_s = trajectory.cycle_time_s;
  for (const auto& c : cameras) mt.aperture = mt.aperture || c.f_number.has_value();
  mt.seconds.trace = seconds_since(t_start);

  detail::measure_resolution(trajectory, frame_ids, stride, result.observations, options.quantile, out, mt);
  detail::measure_coverage(m, options, stride, result);

  // Clearance between the part (and fixtures) and each device's housing box over the scan.
  mt.min_clearance_mm = std::numeric_limits<double>::infinity();
  if (options.clearance && housing.size_mm.minCoeff() > 0 && !trajectory.frames.empty()) {
    std::vector<Eigen::Vector3d> centres = tracer.camera_centres_rig();
    centres.push_back(laser.origin_rig);
    std::vector<const Mesh*> meshes{&m.part_table};
    for (const auto& f : m.fixtures) meshes.push_back(&f);
    mt.min_clearance_mm = detail::min_clearance_mm(meshes, m.clusters, trajectory, centres, 0.5 * housing.size_mm);
    mt.collision = mt.min_clearance_mm < 0;
  }
  mt.seconds.total = seconds_since(t_start);
  return result;
}

double coverage_radius_for(const Metrics& m, int frame_stride) {
  const double spacing = std::max(m.ps_x_mm.median, m.ps_surface_mm.median * std::max(1, frame_stride));
  return std::max(1e-12, 1.5 * spacing);
}

std::vector<MeasuredPoint> Simulator::measure(const ScanResult& ideal, const std::vector<CameraModel>& cameras,
                                              const LaserModel& laser, const Trajectory& trajectory,
                                              const NoiseSpec& noise, std::uint64_t seed) const {
  std::vector<MeasuredPoint> out(ideal.observations.size());
  measure_range(ideal, cameras, laser, trajectory, noise, seed, 0, out.size(), out.data());
  return out;
}

void Simulator::measure_range(const ScanResult& ideal, const std::vector<CameraModel>& cameras,
                              const LaserModel& laser, const Trajectory& trajectory, const NoiseSpec& noise,
                              std::uint64_t seed, std::size_t first, std::size_t last, MeasuredPoint* out) const {
  const Impl& m = *impl_;
  const auto& obs = ideal.observations;
  auto frame_boundary = [&](std::size_t i) { return i == 0 || i == obs.size() || obs[i].frame != obs[i - 1].frame; };
  if (first > last || last > obs.size() || !frame_boundary(first) || !frame_boundary(last))
    throw std::invalid_argument(fmt::format("measure_range: [{}, {}) does not start and end at frames of the {} observations",
                                            first, last, obs.size()));
  // The part frame of the outputs is in mm: the part file in mm times [part] scale, before
  // rotate_deg and translate_mm (DESIGN.md "CAD import and units"), so no division by the scale.
  const Eigen::Isometry3d T_part_from_table = m.T_table_from_part.inverse();
  // The scan's own triangulation: the ideal uv gives back the scan's point bit for bit.
  std::vector<detail::Triangulator> triangulators;
  for (const auto& cam : cameras) triangulators.emplace_back(cam, laser);
  // The noise model (noise.hpp): every draw is a pure function of (seed, frame or observation
  // index), so the result does not depend on the range or on the threads; the exact scan is trial
  // 0 of its seed (the Monte Carlo trial 0 draws the same deviates).
  NoiseModel model(noise);
  if (model.per_point_sigma()) {  // the physics model: each point's sigma from the scan
    if (ideal.sigma_v_px.size() != obs.size())
      throw std::invalid_argument("measure_range: [noise] model = \"physics\" needs the scan's per-point sigma "
                                  "(Simulator::stripe_sigma)");
    // A view of the scan's array (not owned: the scan outlives this call).
    model.set_point_sigma(std::shared_ptr<const std::vector<float>>(std::shared_ptr<void>(), &ideal.sigma_v_px));
  }
  const NoiseModel::Keys keys = NoiseModel::keys(seed, 0);
  const NoiseModel::PointSampler draw_v = model.point_sampler(keys);  // once, not per point
  // Frame boundaries: one frame offset per frame.
  std::vector<std::size_t> starts;
  for (std::size_t i = first; i < last; ++i)
    if (i == first || obs[i].frame != obs[i - 1].frame) starts.push_back(i);
  starts.push_back(last);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, starts.size() - 1, 4), [&](const auto& r) {
    for (std::size_t b = r.begin(); b != r.end(); ++b) {
      const int frame = obs[starts[b]].frame;
      const FramePose& pose = trajectory.frames[frame];
      // eq. (11): one 3D offset per frame (positioning), plus desynchronisation along the motion.
      const Eigen::Vector3d offset = model.frame_noise()
                                         ? model.offset_rig_mm(keys, static_cast<std::uint64_t>(frame),
                                                               pose.velocity_rig_mm_s)
                                         : Eigen::Vector3d::Zero();
      const Eigen::Isometry3d T_table_from_rig = pose.T_rig_from_table.inverse();
      for (std::size_t i = starts[b]; i < starts[b + 1]; ++i) {
        const Observation& o = obs[i];
        const detail::Triangulator& tri = triangulators.at(static_cast<std::size_t>(o.camera));
        Eigen::Vector2d uv = o.uv;
        const auto ideal_rig = tri.point(uv.x(), uv.y());
        MeasuredPoint& mp = out[i - first];
        mp.ideal_rig_mm = ideal_rig ? *ideal_rig : Eigen::Vector3d(pose.T_rig_from_table * o.ideal_table);
        Eigen::Vector3d p_rig = mp.ideal_rig_mm;
        bool moved = false;
        if (model.point_noise()) {  // eq. (7): the stripe centre misidentified on v
          uv.y() += draw_v(i);
          moved = true;
        }
        // A 3D camera reports v in steps of its peak mode (catalog::Camera::v_step_px).
        if (const double step = cameras[static_cast<std::size_t>(o.camera)].v_step_px; step > 0) {
          uv.y() = std::round(uv.y() / step) * step;
          moved = true;
        }
        if (moved)
          if (auto t = tri.point(uv.x(), uv.y())) p_rig = *t;
        p_rig += offset;
        mp.uv = uv;
        mp.part_mm = T_part_from_table * (T_table_from_rig * p_rig);
      }
    }
  });
}

}  // namespace lts::sim
