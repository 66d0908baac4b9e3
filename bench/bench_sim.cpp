// bench_sim: the simulator's ray throughput against a bare Embree loop on the same rays.
//
// The bare loop traces, per frame, the same laser fan in 16-wide packets (rtcIntersect16) and one
// shadow ray per hit towards each camera (rtcOccluded16), over the same frames and thread count,
// and does nothing else. The simulator does that plus refinement in double, projection,
// distortion, one point per column and triangulation. Both are timed side by side, alternating,
// and the medians and their ratio are printed. Between them, two floor loops (columns_floor_loop)
// do only part of the simulator's per-point work on the same rays: what they reach bounds from
// above what any simulator of this scan can reach.
//
//   build/bin/bench_sim [--scene examples/blade.toml] [--threads 2] [--repeats 5] [--subdivide N]
//                       [--samples S] [--frames F]
// --samples sets the laser samples per frame, --frames keeps F frames spread evenly over the scan
// (scaling with laser samples and frames).
#include <embree3/rtcore.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "bench_util.hpp"
#include "lts/catalog/catalog.hpp"
#include "lts/sim/scene.hpp"
#include "lts/sim/simulator.hpp"

namespace {

using namespace lts;
using clk = std::chrono::steady_clock;

using bench::median;

// Splits every triangle into 4 (midpoints), n times: 4^n more triangles, same surface.
sim::Mesh subdivide(sim::Mesh m, int n) {
  for (int it = 0; it < n; ++it) {
    sim::Mesh out;
    out.name = m.name;
    out.group_names = m.group_names;
    out.vertices_mm = m.vertices_mm;
    for (std::size_t t = 0; t < m.triangles.size(); ++t) {
      const auto& tri = m.triangles[t];
      int mid[3];
      for (int k = 0; k < 3; ++k) {
        mid[k] = static_cast<int>(out.vertices_mm.size());
        out.vertices_mm.push_back(0.5 * (m.vertices_mm[tri[k]] + m.vertices_mm[tri[(k + 1) % 3]]));
      }
      const int g = m.group_of_triangle[t];
      for (const Eigen::Vector3i& nt : {Eigen::Vector3i(tri[0], mid[0], mid[2]), Eigen::Vector3i(mid[0], tri[1], mid[1]),
                                         Eigen::Vector3i(mid[2], mid[1], tri[2]), Eigen::Vector3i(mid[0], mid[1], mid[2])}) {
        out.triangles.push_back(nt);
        out.group_of_triangle.push_back(g);
      }
    }
    m = std::move(out);
  }
  return m;
}

struct Bare {
  RTCDevice device;
  RTCScene scene;
  Eigen::Vector3d centre;
};

Bare make_bare(const sim::Mesh& table_mesh, int threads) {
  Bare b;
  b.device = rtcNewDevice(fmt::format("threads={}", threads).c_str());
  b.scene = rtcNewScene(b.device);
  rtcSetSceneFlags(b.scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(b.scene, RTC_BUILD_QUALITY_HIGH);
  b.centre = table_mesh.bounds().center();
  RTCGeometry g = rtcNewGeometry(b.device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                         3 * sizeof(float), table_mesh.vertices_mm.size()));
  for (std::size_t i = 0; i < table_mesh.vertices_mm.size(); ++i)
    for (int k = 0; k < 3; ++k) vb[3 * i + k] = static_cast<float>(table_mesh.vertices_mm[i][k] - b.centre[k]);
  auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                            3 * sizeof(unsigned), table_mesh.triangles.size()));
  for (std::size_t i = 0; i < table_mesh.triangles.size(); ++i)
    for (int k = 0; k < 3; ++k) ib[3 * i + k] = static_cast<unsigned>(table_mesh.triangles[i][k]);
  rtcCommitGeometry(g);
  rtcAttachGeometry(b.scene, g);
  rtcReleaseGeometry(g);
  rtcCommitScene(b.scene);
  return b;
}

// The fan's ray directions in the rig frame, one per laser sample.
std::vector<Eigen::Vector3d> fan_dirs(const sim::LaserModel& laser) {
  std::vector<Eigen::Vector3d> dirs(laser.samples);
  for (int i = 0; i < laser.samples; ++i) dirs[i] = laser.ray_dir(i);
  return dirs;
}

// One frame's laser fan from o (local frame) in 16-wide packets: hit[i] and, where hit, hits[i]
// (local frame, float). Returns the rays traced.
inline std::size_t laser_packets(const Bare& b, const Eigen::Isometry3d& T, const Eigen::Vector3f& o,
                                 const std::vector<Eigen::Vector3d>& dirs, RTCIntersectContext& ctx,
                                 std::vector<Eigen::Vector3f>& hits, std::vector<char>& hit) {
  const int S = static_cast<int>(dirs.size());
  std::size_t rays = 0;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  for (int base = 0; base < S; base += 16) {
    alignas(64) RTCRayHit16 rh;
    alignas(64) int valid[16];
    for (int k = 0; k < 16; ++k) {
      const int i = std::min(base + k, S - 1);
      valid[k] = base + k < S ? -1 : 0;
      const Eigen::Vector3f d = (T.linear() * dirs[i]).cast<float>();
      rh.ray.org_x[k] = o.x(); rh.ray.org_y[k] = o.y(); rh.ray.org_z[k] = o.z();
      rh.ray.dir_x[k] = d.x(); rh.ray.dir_y[k] = d.y(); rh.ray.dir_z[k] = d.z();
      rh.ray.tnear[k] = 0; rh.ray.tfar[k] = std::numeric_limits<float>::infinity();
      rh.ray.time[k] = 0; rh.ray.mask[k] = 0xFFFFFFFFu; rh.ray.id[k] = 0; rh.ray.flags[k] = 0;
      rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
    }
    rtcIntersect16(valid, b.scene, &ctx, &rh);
    for (int k = 0; k < 16 && base + k < S; ++k) {
      ++rays;
      hit[base + k] = rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
      if (hit[base + k]) {
        const Eigen::Vector3f d(rh.ray.dir_x[k], rh.ray.dir_y[k], rh.ray.dir_z[k]);
        hits[base + k] = o + rh.ray.tfar[k] * d;
      }
    }
  }
  return rays;
}

// One shadow ray per hit towards the camera centre c (local frame), 16 to a packet; after each
// packet, on_packet(base, ray) sees the results of the hits idx[base..base + 15]. Returns the rays.
template <class OnPacket>
std::size_t shadow_packets(const Bare& b, const Eigen::Vector3f& c, const std::vector<char>& hit, RTCIntersectContext& ctx,
                           const std::vector<Eigen::Vector3f>& hits, std::vector<int>& idx, OnPacket&& on_packet) {
  std::size_t rays = 0;
  rtcInitIntersectContext(&ctx);
  idx.clear();
  for (int i = 0; i < static_cast<int>(hit.size()); ++i) if (hit[i]) idx.push_back(i);
  for (std::size_t base = 0; base < idx.size(); base += 16) {
    alignas(64) RTCRay16 ray;
    alignas(64) int valid[16];
    for (int k = 0; k < 16; ++k) {
      const std::size_t j = std::min(base + k, idx.size() - 1);
      valid[k] = base + k < idx.size() ? -1 : 0;
      const Eigen::Vector3f p = hits[idx[j]];
      const Eigen::Vector3f to = c - p;
      const float dist = to.norm();
      const Eigen::Vector3f d = to / dist;
      ray.org_x[k] = p.x(); ray.org_y[k] = p.y(); ray.org_z[k] = p.z();
      ray.dir_x[k] = d.x(); ray.dir_y[k] = d.y(); ray.dir_z[k] = d.z();
      ray.tnear[k] = 1e-3f; ray.tfar[k] = dist - 1e-3f;
      ray.time[k] = 0; ray.mask[k] = 0xFFFFFFFFu; ray.id[k] = 0; ray.flags[k] = 0;
    }
    rtcOccluded16(valid, b.scene, &ctx, &ray);
    rays += std::min<std::size_t>(16, idx.size() - base);
    on_packet(base, ray);
  }
  return rays;
}

// The bare loop: returns the number of rays traced.
std::size_t bare_loop(const Bare& b, const sim::LaserModel& laser, const std::vector<sim::CameraModel>& cams,
                      const sim::Trajectory& traj) {
  std::atomic<std::size_t> rays{0};
  const std::vector<Eigen::Vector3d> dirs = fan_dirs(laser);
  const int S = laser.samples;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, traj.frames.size(), 1), [&](const auto& r) {
    RTCIntersectContext ctx;
    std::vector<Eigen::Vector3f> hits(S);
    std::vector<char> hit(S);
    std::vector<int> idx;
    std::size_t local = 0;
    for (std::size_t f = r.begin(); f != r.end(); ++f) {
      const Eigen::Isometry3d T = traj.frames[f].T_rig_from_table.inverse();
      const Eigen::Vector3f o = (T * laser.origin_rig - b.centre).cast<float>();
      local += laser_packets(b, T, o, dirs, ctx, hits, hit);
      for (const auto& cam : cams) {
        const Eigen::Vector3f c = (T * cam.centre_rig() - b.centre).cast<float>();
        local += shadow_packets(b, c, hit, ctx, hits, idx, [](std::size_t, const RTCRay16&) {});
      }
    }
    rays += local;
  });
  return rays;
}

// Part of what any simulator of this scan must add to the bare loop: each frame's hits projected into
// each camera (pinhole, no distortion), and one (u, v) per image column written for every column
// the segment between two consecutive visible hits crosses (linear in the image), 16 bytes a point,
// appended to the thread's own array (no frame order, no nearest-crossing test, no refinement,
// no triangulation, no resolution values). It traces the bare loop's rays, in the same packets.
// With `triangulate`, each point is also triangulated from its (u, v) with the laser plane (eq. 5,
// pinhole, one division) and the rig-frame point written too: 40 bytes a point.
struct ColumnPoint {
  double v;
  std::int32_t column, frame;
};
struct ColumnPoint3 {
  ColumnPoint uv;
  double x, y, z;
};
struct ColumnOut {
  tbb::enumerable_thread_specific<std::vector<ColumnPoint>> uv;
  tbb::enumerable_thread_specific<std::vector<ColumnPoint3>> xyz;
  std::size_t size() {
    std::size_t n = 0;
    for (const auto& v : uv) n += v.size();
    for (const auto& v : xyz) n += v.size();
    return n;
  }
};

std::size_t columns_floor_loop(const Bare& b, const sim::LaserModel& laser, const std::vector<sim::CameraModel>& cams,
                               const sim::Trajectory& traj, bool triangulate, ColumnOut& out) {
  for (auto& v : out.uv) v.clear();  // capacity and mapped pages kept from the last repeat
  for (auto& v : out.xyz) v.clear();
  std::atomic<std::size_t> rays{0};
  const std::vector<Eigen::Vector3d> dirs = fan_dirs(laser);
  const int S = laser.samples;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, traj.frames.size(), 1), [&](const auto& r) {
    RTCIntersectContext ctx;
    std::vector<Eigen::Vector3f> hits(S);
    std::vector<char> hit(S), seen(S);
    std::vector<Eigen::Vector2d> uv(S);
    std::vector<int> idx;
    std::vector<ColumnPoint>& points = out.uv.local();
    std::vector<ColumnPoint3>& points3 = out.xyz.local();
    std::size_t local = 0;
    for (std::size_t f = r.begin(); f != r.end(); ++f) {
      const Eigen::Isometry3d T = traj.frames[f].T_rig_from_table.inverse();
      const Eigen::Vector3f o = (T * laser.origin_rig - b.centre).cast<float>();
      local += laser_packets(b, T, o, dirs, ctx, hits, hit);
      for (const auto& cam : cams) {
        const Eigen::Vector3f c = (T * cam.centre_rig() - b.centre).cast<float>();
        const Eigen::Isometry3d T_cam_from_local =
            cam.T_cam_from_rig * traj.frames[f].T_rig_from_table * Eigen::Translation3d(b.centre);
        local += shadow_packets(b, c, hit, ctx, hits, idx, [&](std::size_t base, const RTCRay16& ray) {
          for (int k = 0; k < 16 && base + k < idx.size(); ++k) {
            const int i = idx[base + k];
            const Eigen::Vector3d pc = T_cam_from_local * hits[i].cast<double>();
            seen[i] = ray.tfar[k] >= 0 && pc.z() > 0;
            if (seen[i]) uv[i] = Eigen::Vector2d(cam.K.fx_px * pc.x() / pc.z() + cam.K.cx_px, cam.K.fy_px * pc.y() / pc.z() + cam.K.cy_px);
          }
        });
        const double v_lo = cam.roi_first - 0.5, v_hi = cam.roi_first + cam.roi_count - 0.5;
        // Triangulation (rig frame): P = c + t R (x, y, 1), t = -(n.c + d) / (n.R (x, y, 1)).
        const Eigen::Matrix3d R = cam.T_cam_from_rig.linear().transpose();
        const Eigen::Vector3d centre = cam.centre_rig(), n = laser.plane_normal();
        const double num = -(n.dot(centre) + laser.plane_d());
        for (int i = 0; i + 1 < S; ++i) {
          if (!hit[i] || !hit[i + 1] || !seen[i] || !seen[i + 1]) continue;
          const Eigen::Vector2d a = uv[i], q = uv[i + 1];
          const double lo = std::max(std::min(a.x(), q.x()), -1.0), hi = std::min(std::max(a.x(), q.x()), double(cam.K.hres));
          if (!(hi > lo)) continue;
          const double dv_du = (q.y() - a.y()) / (q.x() - a.x());
          for (int col = static_cast<int>(std::ceil(lo)); col <= static_cast<int>(std::floor(hi)); ++col) {
            const double v = a.y() + (col - a.x()) * dv_du;
            if (!(col >= 0 && col < cam.K.hres && v >= v_lo && v < v_hi)) continue;
            const ColumnPoint cp{v, col, static_cast<std::int32_t>(f)};
            if (!triangulate) {
              points.push_back(cp);
              continue;
            }
            const double x = (col - cam.K.cx_px) / cam.K.fx_px, y = (v - cam.K.cy_px) / cam.K.fy_px;
            const Eigen::Vector3d dir = R.col(0) * x + R.col(1) * y + R.col(2);
            const Eigen::Vector3d P = centre + (num / n.dot(dir)) * dir;
            points3.push_back({cp, P.x(), P.y(), P.z()});
          }
        }
      }
    }
    rays += local;
  });
  return rays;
}

}  // namespace

int main(int argc, char** argv) {
  std::string scene_path = std::string(LTS_SOURCE_DIR) + "/examples/blade.toml";
  int threads = 2, repeats = 5, subdiv = 0, samples = 0, frames = 0;
  CLI::App app{"bench_sim: the simulator's ray throughput against a bare Embree loop on the same rays"};
  bench::add_run_options(app, scene_path, threads, &repeats);
  app.add_option("--subdivide", subdiv, "split each triangle into 4 this many times");
  app.add_option("--samples", samples, "laser samples per frame (default: the scene's)");
  app.add_option("--frames", frames, "keep this many frames, spread evenly over the scan (default: all)");
  if (auto status = lts::apps::parse_command_line(app, argc, argv, "bench_sim")) return *status;
  tbb::global_control control(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
  const sim::Scene scene = sim::read_scene(scene_path, catalog::Catalog::builtin());
  sim::Mesh part = subdivide(sim::load_mesh(scene.part_mesh), subdiv);
  const sim::Simulator simulator(part, scene.part, {}, scene.coverage, threads);
  auto [cams, laser, traj] = sim::scan_setup(scene, simulator);
  if (samples > 0) laser.samples = samples;
  if (frames > 0 && static_cast<std::size_t>(frames) < traj.frames.size()) {
    std::vector<sim::FramePose> kept;
    for (int k = 0; k < frames; ++k)
      kept.push_back(traj.frames[static_cast<std::size_t>(k) * (traj.frames.size() - 1) / std::max(1, frames - 1)]);
    traj.frames = std::move(kept);
  }
  const Bare bare = make_bare(simulator.part_table(), threads);

  std::vector<double> t_bare, t_floor, t_floor3, t_trace, t_scan, t_scan_nocov, c_bare, c_scan, c_scan_nocov;
  std::size_t bare_rays = 0, floor_rays = 0, floor_points = 0, sim_rays = 0, refined_rays = 0, points = 0;
  ColumnOut floor_out;
  sim::ScanOptions nocov;
  nocov.coverage = false;
  nocov.clearance = false;
  using bench::process_cpu_seconds;
  for (int r = 0; r < repeats; ++r) {
    double c0 = process_cpu_seconds();
    auto t0 = clk::now();
    bare_rays = bare_loop(bare, laser, cams, traj);
    t_bare.push_back(std::chrono::duration<double>(clk::now() - t0).count());
    c_bare.push_back(process_cpu_seconds() - c0);
    t0 = clk::now();
    floor_rays = columns_floor_loop(bare, laser, cams, traj, false, floor_out);
    t_floor.push_back(std::chrono::duration<double>(clk::now() - t0).count());
    floor_points = floor_out.size();
    t0 = clk::now();
    columns_floor_loop(bare, laser, cams, traj, true, floor_out);
    t_floor3.push_back(std::chrono::duration<double>(clk::now() - t0).count());
    c0 = process_cpu_seconds();
    t0 = clk::now();
    {
      const auto res = simulator.scan(cams, laser, traj, scene.housing);
      t_scan.push_back(std::chrono::duration<double>(clk::now() - t0).count());
      c_scan.push_back(process_cpu_seconds() - c0);
      t_trace.push_back(res.metrics.seconds.trace);
      sim_rays = res.metrics.rays;
      refined_rays = res.metrics.refined_rays;
      points = res.metrics.points;
    }
    c0 = process_cpu_seconds();
    t0 = clk::now();
    { const auto res = simulator.scan(cams, laser, traj, scene.housing, nocov); t_scan_nocov.push_back(std::chrono::duration<double>(clk::now() - t0).count()); }
    c_scan_nocov.push_back(process_cpu_seconds() - c0);
  }
  const double bare_rate = bare_rays / median(t_bare);
  const double trace_rate = sim_rays / median(t_trace);
  fmt::print("bench_sim: {} | {} triangles | {} frames x {} samples | {} camera(s) | {} threads | median of {}\n",
             scene_path, part.triangles.size(), traj.frames.size(), laser.samples, cams.size(), threads, repeats);
  fmt::print("  {:<44} {:>10} {:>12} {:>10} {:>10} {:>10}\n", "", "seconds", "Mrays/s", "ratio", "cpu s", "cpu ratio");
  fmt::print("  {:<44} {:>10.4f} {:>12.2f} {:>10} {:>10.4f} {:>10}\n", "bare Embree loop (16-wide packets)", median(t_bare),
             bare_rate * 1e-6, "1.00", median(c_bare), "1.00");
  fmt::print("  {:<44} {:>10.4f} {:>12.2f} {:>10.2f}\n", "bare loop + one (u, v) per column (the floor)",
             median(t_floor), floor_rays / median(t_floor) * 1e-6, floor_rays / median(t_floor) / bare_rate);
  fmt::print("  {:<44} {:>10.4f} {:>12.2f} {:>10.2f}\n", "  the same + each point triangulated",
             median(t_floor3), floor_rays / median(t_floor3) * 1e-6, floor_rays / median(t_floor3) / bare_rate);
  fmt::print("  {:<44} {:>10.4f} {:>12.2f} {:>10.2f}\n", "simulator: trace + columns + triangulation",
             median(t_trace), trace_rate * 1e-6, trace_rate / bare_rate);
  fmt::print("  {:<44} {:>10.4f} {:>12.2f} {:>10.2f} {:>10.4f} {:>10.2f}\n", "simulator: whole scan, no coverage/clearance",
             median(t_scan_nocov), sim_rays / median(t_scan_nocov) * 1e-6, sim_rays / median(t_scan_nocov) / bare_rate,
             median(c_scan_nocov), median(c_bare) / median(c_scan_nocov));
  fmt::print("  {:<44} {:>10.4f} {:>12.2f} {:>10.2f} {:>10.4f} {:>10.2f}\n", "simulator: whole scan with all metrics", median(t_scan),
             sim_rays / median(t_scan) * 1e-6, sim_rays / median(t_scan) / bare_rate, median(c_scan),
             median(c_bare) / median(c_scan));
  fmt::print("  rays: bare {} | floor {} | simulator {} ({} of them the fan's refinement) | points: floor {}, simulator {}\n",
             bare_rays, floor_rays, sim_rays, refined_rays, floor_points, points);
  rtcReleaseScene(bare.scene);
  rtcReleaseDevice(bare.device);
  return 0;
}
