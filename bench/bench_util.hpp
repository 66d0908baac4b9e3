#pragma once
// Small helpers shared by the benchmarks.
#include <algorithm>
#include <cmath>
#include <ctime>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "cli.hpp"  // apps/: parse_command_line, the programs' own
#include "lts/sim/mesh.hpp"

namespace lts::bench {

// The benches' command lines are CLI11's, parsed as the programs parse theirs
// (apps::parse_command_line: --help on stdout, a bad option or value said in one line on stderr,
// exit 2). The options most benches take: the scene, the worker threads and, where repeats is
// given, the rounds whose median is reported.
inline void add_run_options(CLI::App& app, std::string& scene_path, int& threads, int* repeats = nullptr) {
  app.add_option("--scene", scene_path, "scene file (TOML)")->capture_default_str();
  app.add_option("--threads", threads, "worker threads")->capture_default_str();
  if (repeats) app.add_option("--repeats", *repeats, "rounds, the median reported")->capture_default_str();
}
// The laser line of the benches that render it: its wavelength, its width, the peak detector.
inline void add_line_options(CLI::App& app, double& wavelength_nm, double& line_width_mm, std::string& peak) {
  app.add_option("--wavelength-nm", wavelength_nm, "laser wavelength, nm")->capture_default_str();
  app.add_option("--line-width-mm", line_width_mm, "laser line width, 1/e^2 full width, mm")->capture_default_str();
  app.add_option("--peak", peak, "peak detector: cog, gauss or zero")->capture_default_str();
}

// The median of repeated timings (the upper middle for an even count).
inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// CPU seconds of the whole process (all threads): on a shared, loaded machine the CPU time a step
// needs varies far less than its wall time.
inline double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Moves the top face of a group (its triangles facing +Z at the group's highest Z) into a new
// group `to`, geometry unchanged: features select whole groups, and the blade's "platform" group
// is a whole box, of which the top face is the flat datum a metrologist inspects. Returns the
// triangles moved (0 when the group is missing).
inline int split_top_face(sim::Mesh& m, const std::string& from, const std::string& to) {
  const int gp = m.group_index(from);
  if (gp < 0) return 0;
  double ztop = -1e300;
  for (std::size_t t = 0; t < m.triangles.size(); ++t)
    if (m.group_of_triangle[t] == gp)
      for (int k = 0; k < 3; ++k) ztop = std::max(ztop, m.vertices_mm[m.triangles[t][k]].z());
  m.group_names.push_back(to);
  const int gn = static_cast<int>(m.group_names.size()) - 1;
  int moved = 0;
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    if (m.group_of_triangle[t] != gp) continue;
    if (m.triangle_normal(static_cast<int>(t)).z() < 0.999) continue;
    bool top = true;
    for (int k = 0; k < 3; ++k) top = top && std::abs(m.vertices_mm[m.triangles[t][k]].z() - ztop) < 1e-9;
    if (!top) continue;
    m.group_of_triangle[t] = gn;
    ++moved;
  }
  return moved;
}

}  // namespace lts::bench
