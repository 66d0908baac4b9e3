// bench_cad: STEP/IGES import and tessellation (sim/cad/occt_reader.cpp) on real CAD files of the
// Debian packages occt-misc and gmsh-doc: per file and deflection, the median wall and CPU seconds
// of load_cad, split into its stages (read, XCAF transfer, BRepMesh_IncrementalMesh, building the
// Mesh), with OpenCASCADE's parallel mesher (InParallel), with one thread, and with Delabella's 2D
// Delaunay (IMeshTools_MeshAlgoType), in rotating order in the same minutes. Goal (issue 12): a
// STEP part of 100 k triangles loads in under 1 s.
// Usage: bench_cad [runs (default 5)]
//        bench_cad sweep FILE [runs]   triangles and mesh time over deflection x angular limit
//        bench_cad one FILE DEFL_MM [runs [MODE]]   one case: the four meshers (Watson / Delabella,
//                                            parallel / serial) alternated, or only the MODE-th
//                                            (0 W par, 1 W ser, 2 D par, 3 D ser)
//        bench_cad estimate FILE DEFL_MM...   the triangles estimated before meshing (the size
//                                            pre-check) against the mesher's, the estimate's seconds,
//                                            and the process' peak resident MB (VmHWM) after each
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "bench_util.hpp"
#include "lts/sim/cad_import.hpp"

using namespace lts;

namespace {

struct Times {
  std::vector<double> wall, cpu, read, transfer, mesh, convert;
  std::size_t triangles = 0;
  double largest_face = 0;  // the share of the triangles in the face with the most
};

void run_once(const std::string& file, const sim::Tessellation& tess, Times& t) {
  sim::CadInfo info;
  const double c0 = bench::process_cpu_seconds();
  const auto t0 = std::chrono::steady_clock::now();
  const sim::Mesh m = sim::load_cad(file, tess, &info);
  t.wall.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  t.cpu.push_back(bench::process_cpu_seconds() - c0);
  t.read.push_back(info.read_s);
  t.transfer.push_back(info.transfer_s);
  t.mesh.push_back(info.mesh_s);
  t.convert.push_back(info.convert_s);
  t.triangles = m.triangles.size();
  // The faces are the mesher's parallel tasks: the largest one bounds the parallel speed-up.
  std::vector<std::size_t> per(m.group_names.size(), 0);
  for (int g : m.group_of_triangle) ++per[static_cast<std::size_t>(g)];
  t.largest_face = per.empty() ? 0 : static_cast<double>(*std::max_element(per.begin(), per.end())) /
                                         static_cast<double>(std::max<std::size_t>(1, t.triangles));
}

void print(const char* file, const char* why, double d, const char* mode, const Times& t) {
  using bench::median;
  std::printf("%-18s %-26s %8.4g %-8s %9zu %5.0f%% %7.3f %7.3f | %6.3f %6.3f %6.3f %6.3f\n", file, why, d, mode,
              t.triangles, 100 * t.largest_face, median(t.wall), median(t.cpu), median(t.read), median(t.transfer),
              median(t.mesh), median(t.convert));
}

int sweep(const std::string& file, int runs) {
  std::printf("%-10s %-8s %10s %8s %8s\n", "defl_mm", "angle", "triangles", "mesh_s", "wall_s");
  for (double d : {0.05, 0.01, 0.005, 0.002, 0.001, 0.0005, 0.0003})
    for (double a : {20.0, 10.0, 5.0}) {
      Times t;
      for (int r = 0; r < runs; ++r) run_once(file, {d, a}, t);  // the default mesher
      std::printf("%-10g %-8g %10zu %8.3f %8.3f\n", d, a, t.triangles, bench::median(t.mesh), bench::median(t.wall));
    }
  return 0;
}

int one(const std::string& file, double d, int runs, int only) {
  const sim::Tessellation modes[4] = {{d, 20, true, false}, {d, 20, false, false}, {d, 20, true, true}, {d, 20, false, true}};
  const char* names[4] = {"W par", "W ser", "D par", "D ser"};
  Times t[4];
  for (int r = 0; r < runs; ++r)
    for (int k = 0; k < 4; ++k)
      if (only < 0 || (k + r) % 4 == only) run_once(file, modes[(k + r) % 4], t[(k + r) % 4]);
  const std::string name = std::filesystem::path(file).filename().string();
  for (int m = 0; m < 4; ++m)
    if (only < 0 || m == only) print(name.c_str(), "given", d, names[m], t[m]);
  return 0;
}

long peak_resident_kb() {
  std::FILE* f = std::fopen("/proc/self/status", "r");
  if (!f) return 0;
  char line[256];
  long kb = 0;
  while (std::fgets(line, sizeof line, f))
    if (std::sscanf(line, "VmHWM: %ld", &kb) == 1) break;
  std::fclose(f);
  return kb;
}

int estimate(const std::string& file, const std::vector<double>& ds) {
  std::printf("%-18s %9s %11s %11s %7s %10s %8s %9s\n", "file", "defl_mm", "estimated", "triangles", "ratio",
              "estimate_s", "mesh_s", "peak_MB");
  const std::string name = std::filesystem::path(file).filename().string();
  for (double d : ds) {
    sim::Tessellation tess;
    tess.deflection_mm = d;
    sim::CadInfo info;
    const sim::Mesh m = sim::load_cad(file, tess, &info);
    const double n = static_cast<double>(m.triangles.size());
    std::printf("%-18s %9.4g %11.0f %11.0f %7.2f %10.3f %8.3f %9.0f\n", name.c_str(), d, info.estimated_triangles, n,
                info.estimated_triangles / n, info.estimate_s, info.mesh_s, peak_resident_kb() / 1024.0);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // each row as it is measured
  if (argc > 2 && std::strcmp(argv[1], "sweep") == 0) return sweep(argv[2], argc > 3 ? std::atoi(argv[3]) : 3);
  if (argc > 3 && std::strcmp(argv[1], "one") == 0) return one(argv[2], std::atof(argv[3]), argc > 4 ? std::atoi(argv[4]) : 3,
                                                          argc > 5 ? std::atoi(argv[5]) : -1);
  if (argc > 3 && std::strcmp(argv[1], "estimate") == 0) {
    std::vector<double> ds;
    for (int i = 3; i < argc; ++i) ds.push_back(std::atof(argv[i]));
    return estimate(argv[2], ds);
  }
  const int runs = argc > 1 ? std::atoi(argv[1]) : 5;
  struct Case {
    const char* file;
    double deflection_mm;  // 0: Tessellation's default (1e-3 of the diagonal)
    const char* why;
  };
  const std::vector<Case> cases = {
      {"/usr/share/opencascade/data/step/screw.step", 0, "default"},
      {"/usr/share/opencascade/data/step/screw.step", 0.005, "pz 0.02 / 4"},
      {"/usr/share/opencascade/data/step/screw.step", 0.0003, "fine (100 k triangles)"},
      {"/usr/share/doc/gmsh-doc/doc/gmsh/demos/boolean/component8.step.gz", 0, "default"},
      {"/usr/share/doc/gmsh-doc/doc/gmsh/demos/boolean/component8.step.gz", 0.005, "pz 0.02 / 4"},
      {"/usr/share/doc/gmsh-doc/doc/gmsh/demos/boolean/component8.step.gz", 0.0007, "fine"},
      {"/usr/share/opencascade/data/step/linkrods.step", 0, "default"},
      {"/usr/share/opencascade/data/step/linkrods.step", 0.0001, "fine (100 k triangles)"},
  };
  std::printf("medians of %d runs, the three meshers in rotating order; stage columns are wall seconds\n", runs);
  std::printf("%-18s %-26s %8s %-8s %9s %6s %7s %7s | %6s %6s %6s %6s\n", "file", "deflection", "defl_mm", "mesher",
              "triangles", "face1", "wall_s", "cpu_s", "read", "transf", "mesh", "conv");
  std::printf("(face1: the share of the triangles in the largest face, the largest of the mesher's parallel tasks)\n");
  for (const auto& c : cases) {
    if (!std::filesystem::exists(c.file)) {
      std::printf("%s: not installed (scripts/install-deps.sh)\n", c.file);
      continue;
    }
    // OCCT's parallel mesher (lts's setting), one thread, and Delabella's 2D Delaunay in parallel.
    const sim::Tessellation modes[3] = {{c.deflection_mm, 20, true, false}, {c.deflection_mm, 20, false, false},
                                        {c.deflection_mm, 20, true, true}};
    const char* mode_names[3] = {"parallel", "serial", "delabell"};
    Times t[3];
    for (int r = 0; r < runs; ++r)
      for (int k = 0; k < 3; ++k) {
        const int m = (k + r) % 3;  // rotate the order, so none always meets a warm or a cold cache
        run_once(c.file, modes[m], t[m]);
      }
    const std::string name = std::filesystem::path(c.file).filename().string();
    for (int m = 0; m < 3; ++m) print(name.c_str(), c.why, c.deflection_mm, mode_names[m], t[m]);
  }
  return 0;
}
