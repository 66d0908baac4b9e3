// The memory a scan will need, before it traces (docs/DESIGN.md "Output sets, memory and runs").
#include "lts/sim/memory.hpp"

#include "../cad/resident.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>

#include <fmt/format.h>

#include "lts/sim/mesh.hpp"  // InputError

namespace lts::sim {

namespace {

// a * b, saturating at SIZE_MAX (an estimate must not wrap round to a small number).
std::size_t mul_sat(std::size_t a, std::size_t b) {
  if (a != 0 && b > std::numeric_limits<std::size_t>::max() / a) return std::numeric_limits<std::size_t>::max();
  return a * b;
}
std::size_t add_sat(std::size_t a, std::size_t b) {
  return b > std::numeric_limits<std::size_t>::max() - a ? std::numeric_limits<std::size_t>::max() : a + b;
}

// Meshes and BVH per part triangle, at their peak (the mesh import, the part in the CAD and table
// frames, normals, Embree's float copy and BVH build, the clearance clusters): the maximum resident
// set of a run refused right after prepare_scene, less that of the 1568-triangle plate, per
// triangle: 1300 B on TR12J_OCC64K.stl (67.5k triangles), 1580 B on head.stl (117.7k; both of the
// Debian package occt-misc).
constexpr std::size_t kBvhBytesPerTriangle = 1600;

std::optional<std::size_t> read_size_file(const char* path) {
  std::ifstream in(path);
  std::string s;
  if (!(in >> s) || s == "max") return std::nullopt;
  try {
    return static_cast<std::size_t>(std::stoull(s));
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

}  // namespace

std::string format_bytes(double b) {
  if (b >= 1e12) return fmt::format("{:.3g} TB", b / 1e12);
  if (b >= 1e9) return fmt::format("{:.3g} GB", b / 1e9);
  if (b >= 1e6) return fmt::format("{:.3g} MB", b / 1e6);
  if (b >= 1e3) return fmt::format("{:.3g} kB", b / 1e3);
  return fmt::format("{:.0f} B", b);
}

std::string MemoryEstimate::text() const {
  std::string s = fmt::format("up to {}: {} frames x {} camera{} x {} columns x {} B per point ({})",
                              format_bytes(static_cast<double>(total())), frames, cameras, cameras == 1 ? "" : "s",
                              cameras ? columns / cameras : 0, bytes_per_point,
                              format_bytes(static_cast<double>(points_bytes)));
  if (images_bytes) s += fmt::format(", frame image {}", format_bytes(static_cast<double>(images_bytes)));
  s += fmt::format(", BVH {}, coverage {}, trajectory {}", format_bytes(static_cast<double>(bvh_bytes)),
                   format_bytes(static_cast<double>(coverage_bytes)), format_bytes(static_cast<double>(trajectory_bytes)));
  return s;
}

MemoryEstimate estimate_scan_memory(const Simulator& simulator, const std::vector<CameraModel>& cameras,
                                    const Trajectory& trajectory, const ScanOptions& options, bool measured_whole,
                                    std::size_t image_frames) {
  MemoryEstimate e;
  const std::size_t stride = static_cast<std::size_t>(std::max(1, options.frame_stride));
  e.frames = (trajectory.frames.size() + stride - 1) / stride;
  e.cameras = cameras.size();
  std::size_t pixels = 0;
  for (const auto& c : cameras) {
    e.columns = add_sat(e.columns, static_cast<std::size_t>(std::max(0, c.K.hres)));
    pixels = std::max(pixels, mul_sat(static_cast<std::size_t>(std::max(0, c.K.hres)),
                                      static_cast<std::size_t>(std::max(0, c.K.vres))));
  }
  // The scan's arrays (Observation, and per point one spacing each across and in height), and
  // with frame images the measured cloud as a whole. With the physics sigma made by the scan
  // (ScanOptions::physics_noise), its two floats per point.
  const bool sigma = options.physics_noise && options.physics_noise->model == NoiseModelKind::physics;
  e.bytes_per_point = sizeof(Observation) + 2 * sizeof(double) + (sigma ? 2 * sizeof(float) : 0) +
                      (measured_whole ? sizeof(MeasuredPoint) : 0);
  e.points_bytes = mul_sat(mul_sat(e.frames, e.columns), e.bytes_per_point);
  // A frame image: float accumulation plus one row of bytes.
  if (image_frames > 0) e.images_bytes = mul_sat(pixels, sizeof(float) + 1);
  e.bvh_bytes = mul_sat(simulator.part_table().triangles.size(), kBvhBytesPerTriangle);
  e.coverage_bytes = mul_sat(simulator.samples().size(), sizeof(CoverageSample) + 1);
  e.trajectory_bytes = mul_sat(trajectory.frames.size(), sizeof(FramePose));
  return e;
}

std::optional<std::size_t> available_memory_bytes() {
  std::optional<std::size_t> avail;
  std::ifstream in("/proc/meminfo");
  std::string key, unit;
  std::size_t value = 0;
  while (in >> key >> value) {
    std::getline(in, unit);
    if (key == "MemAvailable:") {
      avail = value * 1024;  // kB
      break;
    }
  }
  // The limit of this process's cgroup less what the group uses already: v2 (memory.max) or v1
  // (memory.limit_in_bytes; "no limit" reads as about 2^63). In a container the group's folder is
  // often the mount's root, so that is tried too.
  auto lower_to = [&](const std::string& dir, const char* max_name, const char* cur_name) {
    const auto max = read_size_file((dir + "/" + max_name).c_str());
    const auto cur = read_size_file((dir + "/" + cur_name).c_str());
    if (!max || !cur || *max >= (std::size_t{1} << 62)) return false;
    const std::size_t left = *max > *cur ? *max - *cur : 0;
    avail = avail ? std::min(*avail, left) : left;
    return true;
  };
  std::ifstream cg("/proc/self/cgroup");
  std::string line;
  while (std::getline(cg, line)) {
    if (line.rfind("0::", 0) == 0) {
      if (!lower_to("/sys/fs/cgroup" + line.substr(3), "memory.max", "memory.current"))
        lower_to("/sys/fs/cgroup", "memory.max", "memory.current");
    } else if (const auto at = line.find(":memory:"); at != std::string::npos) {
      if (!lower_to("/sys/fs/cgroup/memory" + line.substr(at + 8), "memory.limit_in_bytes", "memory.usage_in_bytes"))
        lower_to("/sys/fs/cgroup/memory", "memory.limit_in_bytes", "memory.usage_in_bytes");
    }
  }
  return avail;
}

std::size_t parse_memory_size(const std::string& text, const std::string& flag) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  std::string unit = text.substr(used);
  while (!unit.empty() && unit.front() == ' ') unit.erase(0, 1);
  for (auto& ch : unit) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
  double scale = 0;
  if (unit.empty() || unit == "B") scale = 1;
  else if (unit == "K" || unit == "KB") scale = 1e3;
  else if (unit == "M" || unit == "MB") scale = 1e6;
  else if (unit == "G" || unit == "GB") scale = 1e9;
  else if (unit == "T" || unit == "TB") scale = 1e12;
  else if (unit == "KIB") scale = 1024.0;
  else if (unit == "MIB") scale = 1024.0 * 1024;
  else if (unit == "GIB") scale = 1024.0 * 1024 * 1024;
  else if (unit == "TIB") scale = 1024.0 * 1024 * 1024 * 1024;
  const double bytes = v * scale;
  if (used == 0 || scale == 0 || !std::isfinite(bytes) || bytes < 1e6 || bytes > 1e18)
    throw InputError(fmt::format("{}: '{}' is not a memory size from 1M to 1000000T (e.g. 500M, 4G, 2GiB)", flag, text));
  return static_cast<std::size_t>(bytes);
}

std::size_t resident_memory_bytes() { return cad_detail::resident_bytes(); }

}  // namespace lts::sim
