// The per-frame tracer of a scan (frame_tracer.hpp): laser fan, visibility, the pair rule and the
// fan's refinement, one point per column (DESIGN.md "Laser line sampling and refinement").
#include "frame_tracer.hpp"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <utility>

namespace lts::sim::detail {

namespace {

constexpr double kCosCorner = 0.93969262078590838;  // cos(20 deg): sharper than this is an edge

// Within 64 px of the ROI: such samples are kept to interpolate the line up to the ROI's edges.
bool near_roi(const CameraModel& cam, const Eigen::Vector2d& uv) {
  constexpr double m = 64;
  return uv.x() >= -0.5 - m && uv.x() < cam.K.hres - 0.5 + m && uv.y() >= cam.roi_first - 0.5 - m &&
         uv.y() < cam.roi_first + cam.roi_count - 0.5 + m;
}

inline double sq(double x) { return x * x; }

// Rolling shutter (DESIGN.md "Rolling shutter"): the row at which column col sees the laser line
// when ROI row r is exposed r * row_time after the frame's pose. During that time a table point
// moves by velocity * dt in the rig, so the lit point X(col, v) (the camera ray on the laser
// plane) must lie on the face's plane moved so far: g(v) = n . (X(col, v) - a - velocity dt(v)) = 0,
// dt(v) = (v - roi_first) row_time, with n, a the face's plane at the frame's pose (rig frame; exact
// for a plane face, first order on a curved one). Solved by the secant method from the frame's
// row v0 (where g = 0 without motion); nullopt where it leaves the ROI or does not converge.
std::optional<double> rolling_row(const Triangulator& tri, const CameraModel& cam, int col, double v0,
                                  const Eigen::Vector3d& n_rig, const Eigen::Vector3d& a_rig,
                                  const Eigen::Vector3d& velocity_rig) {
  const auto g = [&](double v) -> std::optional<double> {
    const auto x = tri.point(col, v);
    if (!x) return std::nullopt;
    return n_rig.dot(*x - a_rig - velocity_rig * ((v - cam.roi_first) * cam.row_time_s));
  };
  double va = v0, vb = v0 + 1.0;
  std::optional<double> ga = g(va), gb = g(vb);
  for (int it = 0; it < 8 && ga && gb; ++it) {
    if (*gb == *ga) break;
    const double vc = vb - *gb * (vb - va) / (*gb - *ga);
    if (!std::isfinite(vc)) return std::nullopt;
    va = vb, ga = gb;
    vb = vc, gb = g(vb);
    if (std::abs(vb - va) < 1e-9) break;
  }
  if (!gb || !(vb >= cam.roi_first - 0.5 && vb < cam.roi_first + cam.roi_count - 0.5)) return std::nullopt;
  return vb;
}

}  // namespace

struct FrameTracer::Frame {
  int frame = 0;  // index into the trajectory's frames
  const FramePose* pose = nullptr;
  Eigen::Isometry3d T_table_from_rig;
  Eigen::Matrix3d R_tr;  // T_table_from_rig's rotation
  Eigen::Vector3d origin_table;
  Eigen::Vector3f origin_local;  // the laser origin in the BVH's frame
  Eigen::Vector3d laser_n_table;
  Eigen::Matrix3d R_rt;  // T_rig_from_table's rotation (the physics sigma's normals; set with a PointSigma only)
};

struct FrameTracer::View {
  std::size_t c = 0;  // camera index
  const CameraModel* cam = nullptr;
  Eigen::Vector3d centre_table;
  Eigen::Isometry3d T_cam_from_table;
};

// The sensor reports one point per column: where the imaged laser line crosses the column centre.
// Where the line crosses a column twice, the crossing nearest the camera wins. The winners live in
// the thread's scratch (best), which holds no candidate between frames: emit_points clears the
// columns [lo, hi] a frame filled.
class FrameTracer::Columns {
  std::vector<Candidate>& best_;
  const CameraModel& cam_;
  int W_;

 public:
  Columns(std::vector<Candidate>& best, const CameraModel& cam) : best_(best), cam_(cam), W_(cam.K.hres), lo(W_) {
    if (best_.size() != static_cast<std::size_t>(W_)) best_.assign(W_, Candidate{});
  }
  // Columns crossed by the imaged line between two points of one face (or a smooth run of
  // faces): linear in (u, v) and depth; the crossing nearest the camera wins a column.
  void fill(const Eigen::Vector2d& a_uv, double a_depth, int a_tri, const Eigen::Vector2d& b_uv, double b_depth,
            int b_tri) {
    const double u0 = a_uv.x(), u1 = b_uv.x();
    const double lo_u = std::min(u0, u1), hi_u = std::max(u0, u1);
    // A colour camera's line is sampled only on its Bayer channel's columns (u % pitch == 0).
    const int pu = cam_.line_pitch_u_px;
    int c0 = std::max(0, static_cast<int>(std::ceil(lo_u)));
    if (pu > 1) c0 = (c0 + pu - 1) / pu * pu;
    const int c1 = std::min(W_ - 1, static_cast<int>(std::floor(hi_u)));
    if (c0 > c1) return;
    lo = std::min(lo, c0);
    hi = std::max(hi, c1);
    const double inv = hi_u > lo_u ? 1.0 / (u1 - u0) : 0.0;
    for (int col = c0; col <= c1; col += pu) {
      if (hi_u == lo_u && col != lo_u) continue;
      const double w = (col - u0) * inv;
      const double depth = a_depth + w * (b_depth - a_depth);
      Candidate& best = best_[col];
      if (depth >= best.depth) continue;
      const double v = a_uv.y() + w * (b_uv.y() - a_uv.y());
      if (!(v >= cam_.roi_first - 0.5 && v < cam_.roi_first + cam_.roi_count - 0.5)) continue;
      best = Candidate{depth, v, w < 0.5 ? a_tri : b_tri};
    }
  }
  int lo, hi = -1;  // the columns filled
};

FrameTracer::FrameTracer(const SimulatorState& m, const std::vector<CameraModel>& cameras, const LaserModel& laser,
                         int samples, const Trajectory& trajectory, const std::vector<int>& frame_ids,
                         const PointSigma* sigma)
    : m_(m), cameras_(cameras), fan_(laser), samples_(samples), trajectory_(trajectory), frame_ids_(frame_ids),
      sigma_(sigma) {
  fan_.samples = samples;
  dirs_rig_.resize(samples);
  for (int i = 0; i < samples; ++i) dirs_rig_[i] = fan_.ray_dir(i);
  dtheta_ = fan_.fan_rad / std::max(1, samples - 1);
  for (const auto& cam : cameras) cam_centres_.push_back(cam.centre_rig());
  for (const auto& cam : cameras) triangulators_.emplace_back(cam, fan_);
  for (const auto& cam : cameras) columns_ += static_cast<std::size_t>(cam.K.hres);
}

void FrameTracer::trace(FrameToken& t, FrameScratch& s) const {
  t.obs.clear();
  t.px.clear();
  t.pz.clear();
  t.sv.clear();
  t.sz.clear();
  t.rays = t.occluded_laser = t.occluded_camera = t.outside_view = t.out_of_focus = 0;
  t.refined_rays = 0;
  t.rolling_skew_max_mm = 0;
  Frame f;
  f.frame = frame_ids_[t.fi];
  f.pose = &trajectory_.frames[f.frame];
  f.T_table_from_rig = f.pose->T_rig_from_table.inverse();
  f.R_tr = f.T_table_from_rig.linear();
  f.origin_table = f.T_table_from_rig * fan_.origin_rig;
  f.origin_local = (f.origin_table - m_.centre).cast<float>();
  f.laser_n_table = f.R_tr * fan_.plane_normal();
  if (sigma_) f.R_rt = f.pose->T_rig_from_table.linear();
  if (s.hits.size() != static_cast<std::size_t>(samples_)) {
    s.hits.assign(samples_, Hit{});
    s.cs.assign(samples_, CamSample{});
    s.visible.assign(samples_, 0);
  }
  trace_fan(f, t, s);
  // Per camera: visibility (shadow rays in packets), projection, one point per column.
  for (std::size_t c = 0; c < cameras_.size(); ++c) {
    View v;
    v.c = c;
    v.cam = &cameras_[c];
    v.centre_table = f.T_table_from_rig * cam_centres_[c];
    v.T_cam_from_table = v.cam->T_cam_from_rig * f.pose->T_rig_from_table;
    select_visible(v, t, s);
    shadow_rays(
        v, s.pending, [&](int i) { return std::pair<const Eigen::Vector3d&, double>(s.hits[i].table, s.cs[i].dist); },
        [&](int i) {
          s.visible[i] = 0;
          t.occluded_camera++;
        });
    t.rays += s.pending.size();
    Columns cols(s.best, *v.cam);
    draw_line(f, v, t, s, cols);
    emit_points(f, v, t, s, cols);
  }
}

// Refines a laser ray's first hit (geom_id, prim_id; direction d, table frame) in double: the ray
// against the hit triangle's plane. h is on the part only for LaserHit::on_part.
FrameTracer::LaserHit FrameTracer::refine_hit(unsigned geom_id, unsigned prim_id, const Eigen::Vector3d& d,
                                              const Eigen::Vector3d& origin_table, Hit& h) const {
  h.on_part = false;
  if (geom_id == RTC_INVALID_GEOMETRY_ID) return LaserHit::missed;
  if (geom_id != m_.part_geom) return LaserHit::fixture;
  const int tri = static_cast<int>(prim_id);
  const Eigen::Vector3d& a = m_.part_table.vertices_mm[m_.part_table.triangles[tri][0]];
  Eigen::Vector3d n = m_.normals[tri];
  double dn = d.dot(n);
  // A back face: the ray started inside the part, unless the triangle is two-sided (its outside
  // unknown, mesh.hpp): then the face the ray meets is the outside.
  if (dn > 0 && m_.part_table.is_two_sided(tri)) {
    n = -n;
    dn = -dn;
  }
  if (!(dn < 0)) return LaserHit::back_face;
  if (fan_.cos_incidence_max > 0 && -dn < fan_.cos_incidence_max) return LaserHit::too_oblique;
  h.t = (a - origin_table).dot(n) / dn;
  h.table = origin_table + h.t * d;
  h.normal = n;
  h.cos_incidence = -dn;
  h.triangle = tri;
  h.on_part = true;
  return LaserHit::on_part;
}

// n laser rays from the frame's laser origin, 16 to a packet (a coherent fan): dir(j) is ray j's
// direction (table frame), on_hit(j, dir, geom_id, prim_id) gets its first hit. The one laser-ray
// routine of the fan's samples and of its refinement.
template <class Dir, class OnHit>
void FrameTracer::laser_rays(const Frame& f, std::size_t n, const Dir& dir, const OnHit& on_hit) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  for (std::size_t base = 0; base < n; base += 16) {
    alignas(64) RTCRayHit16 rh;
    alignas(64) int valid[16];
    Eigen::Vector3d d16[16];
    for (int k = 0; k < 16; ++k) {
      valid[k] = base + k < n ? -1 : 0;
      d16[k] = dir(std::min(base + k, n - 1));
      rh.ray.org_x[k] = f.origin_local.x();
      rh.ray.org_y[k] = f.origin_local.y();
      rh.ray.org_z[k] = f.origin_local.z();
      rh.ray.dir_x[k] = static_cast<float>(d16[k].x());
      rh.ray.dir_y[k] = static_cast<float>(d16[k].y());
      rh.ray.dir_z[k] = static_cast<float>(d16[k].z());
      rh.ray.tnear[k] = 0.0f;
      rh.ray.tfar[k] = std::numeric_limits<float>::infinity();
      rh.ray.time[k] = 0.0f;
      rh.ray.mask[k] = 0xFFFFFFFFu;
      rh.ray.id[k] = static_cast<unsigned>(k);
      rh.ray.flags[k] = 0;
      rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.primID[k] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
    }
    rtcIntersect16(valid, m_.embree->scene(), &ctx, &rh);
    for (int k = 0; k < 16 && base + k < n; ++k) on_hit(base + k, d16[k], rh.hit.geomID[k], rh.hit.primID[k]);
  }
}

// Shadow rays from hits to the view's camera centre, 16 to a packet: for each index i of
// `pending`, point(i) gives the hit (table frame) and its distance to the camera; the ray runs
// from eps_mm off the hit to eps_mm short of the camera, and occluded(i) is called when the scene
// stops it. The one shadow-ray routine of the fan's samples and of its refinement.
template <class Point, class OnOccluded>
void FrameTracer::shadow_rays(const View& v, const std::vector<int>& pending, const Point& point,
                              const OnOccluded& occluded) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  for (std::size_t base = 0; base < pending.size(); base += 16) {
    alignas(64) RTCRay16 ray;
    alignas(64) int valid[16];
    for (int k = 0; k < 16; ++k) {
      const std::size_t j = base + k;
      valid[k] = j < pending.size() ? -1 : 0;
      const auto [table, dist] = point(pending[std::min(j, pending.size() - 1)]);
      const Eigen::Vector3d o = table - m_.centre;
      const Eigen::Vector3d dir = (v.centre_table - table) / dist;
      ray.org_x[k] = static_cast<float>(o.x());
      ray.org_y[k] = static_cast<float>(o.y());
      ray.org_z[k] = static_cast<float>(o.z());
      ray.dir_x[k] = static_cast<float>(dir.x());
      ray.dir_y[k] = static_cast<float>(dir.y());
      ray.dir_z[k] = static_cast<float>(dir.z());
      ray.tnear[k] = static_cast<float>(m_.eps_mm);
      ray.tfar[k] = static_cast<float>(dist - m_.eps_mm);
      ray.time[k] = 0.0f;
      ray.mask[k] = 0xFFFFFFFFu;
      ray.id[k] = static_cast<unsigned>(k);
      ray.flags[k] = 0;
    }
    rtcOccluded16(valid, m_.embree->scene(), &ctx, &ray);
    for (int k = 0; k < 16 && base + k < pending.size(); ++k)
      if (ray.tfar[k] < 0) occluded(pending[base + k]);  // occluded: Embree sets tfar = -inf
  }
}

// The fan's samples: laser rays, their hits refined.
void FrameTracer::trace_fan(const Frame& f, FrameToken& t, FrameScratch& s) const {
  laser_rays(
      f, static_cast<std::size_t>(samples_), [&](std::size_t i) -> Eigen::Vector3d { return f.R_tr * dirs_rig_[i]; },
      [&](std::size_t i, const Eigen::Vector3d& d, unsigned geom_id, unsigned prim_id) {
        t.rays++;
        const LaserHit kind = refine_hit(geom_id, prim_id, d, f.origin_table, s.hits[i]);
        if (kind == LaserHit::fixture) t.occluded_laser++;
        else if (kind == LaserHit::too_oblique) t.outside_view++;
      });
}

// The fan's samples one camera may see: within its view limits and image, in or near its ROI
// (samples just outside the ROI still bound the line's stretch into it: interpolation up to the
// edge columns and rows; farther ones are not traced). Sets s.cs, s.visible and s.pending.
void FrameTracer::select_visible(const View& v, FrameToken& t, FrameScratch& s) const {
  const CameraModel& cam = *v.cam;
  s.pending.clear();
  for (int i = 0; i < samples_; ++i) {
    s.visible[i] = 0;
    const Hit& h = s.hits[i];
    if (!h.on_part) continue;
    const Eigen::Vector3d to_cam = v.centre_table - h.table;
    const double dist = to_cam.norm();
    const double cosv = to_cam.dot(h.normal) / dist;
    const Eigen::Vector3d pc = v.T_cam_from_table * h.table;
    const auto uv = cam.K.image_from_camera(pc);
    if (!(cosv > cam.cos_view_max) || !uv) {
      t.outside_view++;
      continue;
    }
    if (!cam.in_roi(*uv)) {
      t.outside_view++;
      if (!near_roi(cam, *uv)) continue;
    }
    s.cs[i] = CamSample{*uv, pc.z(), dist};
    s.visible[i] = 1;
    s.pending.push_back(i);
  }
}

// The pair rule and the fan's refinement (DESIGN.md "Laser line sampling and refinement").
// Between two visible samples the line is drawn straight where that is exact: both on one
// triangle or one plane, or, across a change of triangle, to the corner where both triangles'
// planes meet the laser plane, when that corner lies between the two samples' fan rays and on
// both triangles (within their edges, to tol_mm). Elsewhere, where the chord cannot be trusted (a
// normal jump over 20 deg, or the rejected corner more than 0.01 px off the chord on the sensor),
// a ray is traced half-way between them (fan parameter) and both halves are treated the same way,
// to kMaxDepth levels and at most kBudgetPerSample extra rays per fan sample in each frame and
// camera. What is left is drawn as a chord where the pair passes the continuity test, else it is
// a gap. The splits are traced level by level, in packets.
// Out of line: kept apart from the per-sample loops, so that inlining there is as before (the
// refinement made the frame's function too big for GCC to inline its helpers).
__attribute__((noinline)) void FrameTracer::draw_line(const Frame& f, const View& v, FrameToken& t,
                                                      FrameScratch& s, Columns& cols) const {
  constexpr int kMaxDepth = 10;
  constexpr double kChordErrorPx = 0.01;
  constexpr std::size_t kBudgetPerSample = 4;
  const CameraModel& cam = *v.cam;
  const int samples = samples_;
  std::size_t budget = kBudgetPerSample * static_cast<std::size_t>(samples);
  const double tol_mm = m_.eps_mm;
  const auto& V = m_.part_table.vertices_mm;
  const auto& Tris = m_.part_table.triangles;
  const Eigen::Vector3d& laser_n_table = f.laser_n_table;
  const Eigen::Vector3d& origin_table = f.origin_table;
  s.extra.clear();
  s.level.clear();
  // Hit k: a fan sample (k < samples) or a refined ray's (s.extra, which only grows here).
  auto hit_of = [&](int k) -> const Hit& { return k < samples ? s.hits[k] : s.extra[k - samples].h; };
  // Within triangle tri's edges (to tol_mm), for a point on its plane.
  auto on_triangle = [&](int tri, const Eigen::Vector3d& x) {
    const Eigen::Vector3i& fc = Tris[tri];
    const Eigen::Vector3d& n = m_.normals[tri];
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d e = V[fc[(k + 1) % 3]] - V[fc[k]];
      if (e.cross(x - V[fc[k]]).dot(n) < -tol_mm * e.norm()) return false;
    }
    return true;
  };
  // Draws the pair (a, b) or queues its split for the next level.
  auto segment = [&](const FanPoint& a, const FanPoint& b, int depth) {
    if (!a.visible || !b.visible) return;
    const Hit& hp = hit_of(a.hit);
    const Hit& hq = hit_of(b.hit);
    const CamSample& p = a.cs;
    const CamSample& q = b.cs;
    const double cos_n = hp.normal.dot(hq.normal);
    // One triangle, or one plane: the line between is straight in 3D, so in the image.
    if (hp.triangle == hq.triangle ||
        (cos_n > 1 - 1e-12 && std::abs(hp.normal.dot(hq.table - hp.table)) <= tol_mm)) {
      cols.fill(p.uv, p.depth, hp.triangle, q.uv, q.depth, hq.triangle);
      return;
    }
    // The corner where both triangles' planes meet the laser plane (Cramer's rule).
    const Eigen::Vector3d n2x3 = hq.normal.cross(laser_n_table), n3x1 = laser_n_table.cross(hp.normal),
                          n1x2 = hp.normal.cross(hq.normal);
    const double det = hp.normal.dot(n2x3);
    // How far the line may leave the chord on the sensor (px): the corner's distance from it,
    // where the corner is off the triangles (tangent planes of a smooth surface meet about
    // twice the chord's sag away); unbounded when the planes do not meet.
    double chord_error_px = std::numeric_limits<double>::infinity();
    if (std::abs(det) > 1e-9) {
      const Eigen::Vector3d corner = (hp.normal.dot(hp.table) * n2x3 + hq.normal.dot(hq.table) * n3x1 +
                                      laser_n_table.dot(origin_table) * n1x2) / det;
      // Between the two fan rays (in the laser plane, seen from the origin), to tol_mm.
      const Eigen::Vector3d ra = hp.table - origin_table, rb = hq.table - origin_table, rc = corner - origin_table;
      const double side = ra.cross(rb).dot(laser_n_table) >= 0 ? 1.0 : -1.0;
      const bool between = rc.dot(ra) > 0 && side * ra.cross(rc).dot(laser_n_table) >= -tol_mm * ra.norm() &&
                           side * rc.cross(rb).dot(laser_n_table) >= -tol_mm * rb.norm();
      const Eigen::Vector3d pc = v.T_cam_from_table * corner;
      const auto uvc = cam.K.image_from_camera(pc);
      if (uvc && between && on_triangle(hp.triangle, corner) && on_triangle(hq.triangle, corner)) {
        cols.fill(p.uv, p.depth, hp.triangle, *uvc, pc.z(), hp.triangle);
        cols.fill(*uvc, pc.z(), hq.triangle, q.uv, q.depth, hq.triangle);
        return;
      }
      if (uvc) {
        const Eigen::Vector2d e = q.uv - p.uv, w = *uvc - p.uv;
        const double len = e.norm();
        chord_error_px = len > 1e-12 ? std::abs(e.x() * w.y() - e.y() * w.x()) / len : w.norm();
      }
    }
    const bool sharp = cos_n <= kCosCorner;
    if (depth < kMaxDepth && budget >= 2 && (sharp || chord_error_px > kChordErrorPx)) {
      budget -= 2;
      s.level.push_back(Split{a, b, depth + 1});
      return;
    }
    // Continuity: consecutive hits no farther apart than the fan step can explain at the
    // steeper of their incidences (3x margin, incidence capped at 87 deg).
    const double cos_inc = std::max(std::min(hp.cos_incidence, hq.cos_incidence), 0.05);
    const double expected = std::max(hp.t, hq.t) * dtheta_ * (b.s - a.s) / cos_inc;
    if ((hq.table - hp.table).squaredNorm() > sq(3.0 * expected + m_.eps_mm)) return;
    cols.fill(p.uv, p.depth, hp.triangle, q.uv, q.depth, hq.triangle);
  };
  for (int i = 0; i + 1 < samples; ++i) {
    if (!s.visible[i] || !s.visible[i + 1]) continue;
    segment(FanPoint{i, s.cs[i], true, static_cast<double>(i)},
            FanPoint{i + 1, s.cs[i + 1], true, static_cast<double>(i + 1)}, 0);
  }
  while (!s.level.empty()) {
    s.splits.swap(s.level);
    s.level.clear();
    const std::size_t n = s.splits.size(), first = s.extra.size();
    trace_splits(f, v, t, s);
    for (std::size_t j = 0; j < n; ++j) {
      const Split& sp = s.splits[j];
      const FanPoint mid = s.extra[first + j].pt;
      segment(sp.a, mid, sp.depth);
      segment(mid, sp.b, sp.depth);
    }
  }
}

// Each level's splits of the fan's refinement: a ray half-way in fan parameter, with the fan
// samples' rules (a front face within the incidence limit; its image, view limits, near the ROI,
// shadow ray), in packets of 16, into s.extra[first, first + s.splits.size()). Extra rays count in
// rays and refined_rays only.
void FrameTracer::trace_splits(const Frame& f, const View& v, FrameToken& t, FrameScratch& s) const {
  const CameraModel& cam = *v.cam;
  const std::size_t n = s.splits.size(), first = s.extra.size();
  s.extra.resize(first + n);
  laser_rays(
      f, n,
      [&](std::size_t j) -> Eigen::Vector3d {
        const Split& sp = s.splits[j];
        const double s_mid = 0.5 * (sp.a.s + sp.b.s);
        const double theta = -0.5 * fan_.fan_rad + fan_.fan_rad * s_mid / (samples_ - 1);
        return f.R_tr * (fan_.R_rig_from_laser * Eigen::Vector3d(std::sin(theta), 0.0, -std::cos(theta)));
      },
      [&](std::size_t j, const Eigen::Vector3d& d, unsigned geom_id, unsigned prim_id) {
        t.rays++, t.refined_rays++;
        Extra& x = s.extra[first + j];
        x.pt = FanPoint{static_cast<int>(samples_ + first + j), CamSample{Eigen::Vector2d::Zero()}, false,
                        0.5 * (s.splits[j].a.s + s.splits[j].b.s)};
        refine_hit(geom_id, prim_id, d, f.origin_table, x.h);  // a fixture, back face or too oblique: no hit
      });
  std::vector<int>& pending = s.pending;
  pending.clear();
  for (std::size_t j = first; j < first + n; ++j) {
    Extra& x = s.extra[j];
    const Hit& h = x.h;
    if (!h.on_part) continue;
    const Eigen::Vector3d to_cam = v.centre_table - h.table;
    const double dist = to_cam.norm();
    const Eigen::Vector3d pc = v.T_cam_from_table * h.table;
    const auto uv = cam.K.image_from_camera(pc);
    if (!(to_cam.dot(h.normal) / dist > cam.cos_view_max) || !uv || !near_roi(cam, *uv)) continue;
    x.pt.cs = CamSample{*uv, pc.z(), dist};
    x.pt.visible = true;
    pending.push_back(static_cast<int>(j));
  }
  shadow_rays(
      v, pending,
      [&](int j) { return std::pair<const Eigen::Vector3d&, double>(s.extra[j].h.table, s.extra[j].pt.cs.dist); },
      [&](int j) { s.extra[j].pt.visible = false; });
  t.rays += pending.size(), t.refined_rays += pending.size();
}

// Triangulates each column's winner once, as the sensor does from its (u, v); the height per
// pixel |dZ_rig/dv| comes from the same ray (analytic Jacobian, triangulation.hpp). With a
// PointSigma, each point's sigma from that point and height per pixel, while they are at hand
// (the values of Simulator::stripe_sigma's pass, which triangulates the stored (u, v) again).
// Clears the winners, and adds the profile's ps_x values.
void FrameTracer::emit_points(const Frame& f, const View& v, FrameToken& t, FrameScratch& s,
                              const Columns& cols) const {
  const CameraModel& cam = *v.cam;
  const Triangulator& tri = triangulators_[v.c];
  const std::size_t first = t.obs.size();
  s.rig.clear();
  s.dz_dv.clear();
  s.cam.clear();
  for (int col = cols.lo; col <= cols.hi; ++col) {
    const Candidate best = s.best[col];
    if (best.triangle < 0) continue;
    s.best[col] = Candidate{};
    double dz_dv = 0;
    double row_v = best.v;
    if (cam.row_time_s > 0) {  // rolling shutter: the line where the part is at this row's time
      const Eigen::Vector3d& a = m_.part_table.vertices_mm[m_.part_table.triangles[best.triangle][0]];
      const Eigen::Vector3d n_rig = f.pose->T_rig_from_table.linear() * m_.normals[best.triangle];
      const std::optional<double> vr =
          rolling_row(tri, cam, col, row_v, n_rig, f.pose->T_rig_from_table * a, f.pose->velocity_rig_mm_s);
      if (!vr) continue;
      row_v = *vr;
      const double skew = f.pose->velocity_rig_mm_s.norm() * cam.row_time_s * (row_v - cam.roi_first);
      t.rolling_skew_max_mm = std::max(t.rolling_skew_max_mm, std::abs(skew));
    }
    Eigen::Vector3d p_cam;
    const auto ideal = tri.point(col, row_v, &dz_dv, sigma_ ? &p_cam : nullptr);
    if (!ideal) continue;
    const Eigen::Vector3d& p = *ideal;
    // Out of focus (DESIGN.md "Optics"): the thin lens' blur circle exceeds the limit outside the
    // depth of field about the focus distance, along the optical axis (camera Z); on a tilted
    // (Scheimpflug) sensor, where the point's own blur circle exceeds blur_max_px.
    if (cam.f_number) {
      const bool out = cam.K.tilt.on ? !(cam.blur_px(cam.T_cam_from_rig * p) <= cam.blur_max_px) : [&] {
        const double z = cam.T_cam_from_rig.linear().row(2).dot(p) + cam.T_cam_from_rig.translation().z();
        return !(z >= cam.dof_near_mm && z <= cam.dof_far_mm);
      }();
      if (out) {
        t.out_of_focus++;
        continue;
      }
    }
    t.obs.push_back(Observation{f.frame, static_cast<int>(v.c), best.triangle, Eigen::Vector2d(col, row_v),
                                f.R_tr * p + f.T_table_from_rig.translation()});
    s.rig.push_back(p);
    if (sigma_) s.dz_dv.push_back(dz_dv), s.cam.push_back(p_cam);
    // ps_z: the height of one v step (one pixel, or a 3D camera's peak-mode step), times a
    // colour camera's channel pitch along v.
    if (std::isfinite(dz_dv))
      t.pz.push_back(std::abs(dz_dv) * (cam.v_step_px > 0 ? cam.v_step_px : 1.0) * cam.line_pitch_v_px);
  }
  // The physics sigma of the profile's points in two loops of their own: the points' geometry,
  // two at a time, then their divisions, table lookups and square roots, four at a time, which
  // in a loop this short overlap from group to group (in one loop with the geometry, or
  // interleaved with the triangulation above, one point's wait for them held up the next).
  if (sigma_) {
    const std::size_t n = t.obs.size(), m = n - first, pairs = (m + 1) / 2;
    const Eigen::Matrix3d R_ct = sigma_->R_cam_from_table(v.c, f.R_rt);
    s.terms.resize(pairs);
    for (std::size_t j = 0; j < pairs; ++j) {
      const std::size_t i0 = 2 * j, i1 = std::min(i0 + 1, m - 1);  // an odd last point twice
      s.terms[j] = sigma_->terms(v.c, R_ct, s.cam[i0], s.dz_dv[i0], t.obs[first + i0].triangle, s.cam[i1],
                                 s.dz_dv[i1], t.obs[first + i1].triangle);
    }
    t.sv.resize(n);
    t.sz.resize(n);
    for (std::size_t j = 0; j < pairs; j += 2) {
      const std::size_t i0 = first + 2 * j;
      sigma_->finish(v.c, s.terms[j], s.terms[std::min(j + 1, pairs - 1)], static_cast<int>(std::min<std::size_t>(4, n - i0)),
                     &t.sv[i0], &t.sz[i0]);
    }
  }
  // ps_x: spacing of neighbouring columns (of the channel, for a colour camera) in this profile.
  const double du = cam.line_pitch_u_px;
  for (std::size_t i = first; i + 1 < t.obs.size(); ++i)
    if (t.obs[i + 1].uv.x() - t.obs[i].uv.x() == du)
      t.px.push_back((s.rig[i + 1 - first] - s.rig[i - first]).squaredNorm());
}

}  // namespace lts::sim::detail
