// CAD file names, the dlopen of the OpenCASCADE module (sim/cad/occt_reader.cpp, liblts_cad.so),
// part units and up axis, size warnings, --list-groups (DESIGN.md "CAD import and units").
#include "lts/sim/cad_import.hpp"
#include "lts/sim/memory.hpp"

#include "../cad/file_names.hpp"

#include <dlfcn.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <string>

#include <fmt/format.h>

namespace lts::sim {
namespace {

using cad_detail::format_extension;
using cad_detail::is_brep_ext;
using cad_detail::is_iges_ext;
using cad_detail::is_step_ext;
using cad_detail::lower;

// The module's lts_cad_read_v6: path, tessellation, mm per unit of the user's --units (0: the
// file's own; the deflection is meant in it), the mesh, the file's info, the error message.
using ReadFn = int (*)(const char*, const Tessellation*, double, Mesh*, CadInfo*, std::string*);

// liblts_cad.so beside the running program (build/bin), else where the build put it.
ReadFn cad_module(const std::string& name) {
  static std::once_flag once;
  static ReadFn fn = nullptr;
  static std::string why;
  std::call_once(once, [] {
    std::vector<std::string> tried;
    std::error_code ec;
    const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
    if (!ec) tried.push_back((exe.parent_path() / "liblts_cad.so").string());
#ifdef LTS_CAD_MODULE
    tried.push_back(LTS_CAD_MODULE);
#endif
    for (const auto& p : tried) {
      if (!std::filesystem::exists(p)) continue;
      void* h = ::dlopen(p.c_str(), RTLD_NOW | RTLD_LOCAL);
      if (!h) {
        why = ::dlerror();
        continue;
      }
      fn = reinterpret_cast<ReadFn>(::dlsym(h, "lts_cad_read_v6"));
      if (fn) return;
      why = p + ": no lts_cad_read_v6 (a module of another build)";
    }
    if (why.empty()) why = "liblts_cad.so not found beside the program";
  });
  if (!fn) throw InputError(fmt::format("{}: STEP/IGES import is not available: {}", name, why));
  return fn;
}

}  // namespace

bool is_cad_file(const std::filesystem::path& path) {
  const std::string e = format_extension(path);
  return is_step_ext(e) || is_iges_ext(e) || is_brep_ext(e);
}

namespace {

// load_cad with the user's unit for the file's numbers (mm per unit; 0: the file's own), in which
// tess.deflection_mm is meant.
Mesh load_cad_in(const std::filesystem::path& path, const Tessellation& tess, double mm_per_given_unit,
                 CadInfo* info_out) {
  const std::string name = path.string();
  const ReadFn read = cad_module(name);
  Mesh mesh;
  CadInfo info;
  std::string error;
  const int status = read(name.c_str(), &tess, mm_per_given_unit, &mesh, &info, &error);
  if (info_out) *info_out = info;  // also on a refusal: the B-rep's size where it was measured
  if (status == 2) throw InputError(error);
  if (status != 0) throw std::runtime_error(error);
  return mesh;
}

}  // namespace

Mesh load_cad(const std::filesystem::path& path, const Tessellation& tess, CadInfo* info_out) {
  return load_cad_in(path, tess, 0, info_out);
}

double mm_per_unit(const std::string& unit, const std::string& what) {
  if (unit == "mm") return 1;
  if (unit == "cm") return 10;
  if (unit == "m") return 1000;
  if (unit == "in") return 25.4;
  throw InputError(fmt::format("{}: unknown unit '{}' (known: mm, cm, m, in)", what, unit));
}

std::string default_units(const std::filesystem::path& path) {
  const std::string e = format_extension(path);
  if (e == ".gltf" || e == ".glb") return "m";  // glTF 2.0 specification, 3.5: metres
  // IFC: assimp's reader converts the file's IfcSIUnit to metres (and turns the file's Z-up to +Y
  // up, below): AC14-FZK-Haus.ifc (METRE, storeys at 0 and 2.7) comes out 18 x 7.3 x 16, y the height.
  if (e == ".ifc") return "m";
  if (is_brep_ext(e)) return "mm";  // a BREP file has no unit: OpenCASCADE's (and lts's) mm
  if (is_cad_file(path)) return "file";
  return "mm";
}

std::string default_up(const std::filesystem::path& path) {
  const std::string e = format_extension(path);
  if (e == ".gltf" || e == ".glb") return "y";  // glTF 2.0 specification, 3.4: +Y up
  if (e == ".ifc") return "y";                   // as assimp's IFC reader gives it (above)
  return "z";
}

std::string size_warning(const Eigen::Vector3d& size_mm, const std::string& units_applied) {
  const double big = size_mm.maxCoeff();
  if (!(big > 0)) return "the part has no extent (all its vertices coincide)";
  const std::string now = units_applied == "file" ? "the file's own unit" : units_applied;
  if (big < 1.0)
    return fmt::format("the part is {:.4g} mm across, smaller than 1 mm, read in {}: if its file is in metres, "
                       "--units m makes it {:.4g} mm; in inches, --units in makes it {:.4g} mm",
                       big, now, 1000 * big, 25.4 * big);
  if (big > 5000.0) {
    // The power of ten that brings the largest side to at most 1 m.
    const double s = std::pow(10.0, -std::ceil(std::log10(big / 1000.0)));
    return fmt::format("the part is {:.4g} mm across, larger than 5 m, read in {}: if that is not the file's unit, "
                       "give --units, or --scale ({:g} makes it {:.4g} mm)",
                       big, now, s, s * big);
  }
  return {};
}

// The resident size at which the CAD mesher stops: what the process holds now plus the budget
// (--max-memory, else 80 % of what is available: the scan after it needs room too).
std::size_t mesh_memory_limit(std::size_t budget_bytes) {
  std::size_t budget = budget_bytes;
  if (budget == 0) {
    const std::optional<std::size_t> avail = available_memory_bytes();
    if (!avail) return 0;
    budget = *avail / 5 * 4;
  }
  return resident_memory_bytes() + budget;
}

Mesh load_part(const std::filesystem::path& path, const PartUnits& units, PartReport* report) {
  const std::string name = path.string();
  PartReport r;
  r.up = units.up.empty() ? default_up(path) : units.up;
  if (r.up != "z" && r.up != "y") throw InputError(fmt::format("{}: unknown up axis '{}' (known: z, y)", name, r.up));
  Mesh mesh;
  double scale = 1;
  if (is_cad_file(path)) {
    CadInfo info;
    Tessellation tess;
    tess.deflection_mm = units.deflection_mm;
    tess.max_resident_bytes = mesh_memory_limit(units.max_memory_bytes);
    // In mm by the file's own unit; the deflection is meant in the user's unit where one is given.
    try {
      mesh = load_cad_in(path, tess, units.units.empty() ? 0.0 : mm_per_unit(units.units, name), &info);
    } catch (const InputError& e) {
      // Refused before meshing on its estimate: say too where the size looks like a wrong unit
      // (the size warning every part gets, from the B-rep's box in the unit the file is read in).
      if (info.estimated_triangles <= 0 || !(info.brep_size_mm.maxCoeff() > 0)) throw;
      const double file = info.mm_per_file_unit > 0 ? info.mm_per_file_unit : 1;
      const double s = units.units.empty() ? 1.0 : mm_per_unit(units.units, name) / file;
      const std::string why = size_warning(s * info.brep_size_mm, units.units.empty() ? "file" : units.units);
      if (why.empty()) throw;
      throw InputError(std::string(e.what()) + "; " + why);
    }
    r.cad = info;
    if (units.units.empty() && info.format == "BREP") {
      r.units = "mm";  // BREP stores no unit
      r.units_source = "format default";
    } else if (units.units.empty()) {
      r.units = "file";
      r.units_source = info.file_unit.empty() ? "the file's unit" : fmt::format("the file's unit, {}", lower(info.file_unit));
    } else {
      // Said by the user: the file's numbers are read in that unit instead of the file's own.
      r.units = units.units;
      r.units_source = "given";
      const double file = info.mm_per_file_unit > 0 ? info.mm_per_file_unit : 1;
      scale = mm_per_unit(units.units, name) / file;
    }
  } else {
    mesh = load_mesh(path);
    r.units = units.units.empty() ? default_units(path) : units.units;
    r.units_source = units.units.empty() ? "format default" : "given";
    scale = mm_per_unit(r.units, name);
  }
  const Eigen::Matrix3d A = r.up == "y" ? Eigen::Matrix3d(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()))
                                        : Eigen::Matrix3d::Identity();
  if (scale != 1 || r.up != "z")
    for (auto& v : mesh.vertices_mm) v = scale * (A * v);
  const Eigen::AlignedBox3d b = mesh.bounds();
  r.size_mm = b.isEmpty() ? Eigen::Vector3d::Zero() : Eigen::Vector3d(b.sizes());
  r.warning = size_warning(r.size_mm, r.units);
  if (report) *report = r;
  return mesh;
}

std::string list_groups(const Mesh& mesh) {
  const std::size_t n = mesh.group_names.size();
  std::vector<int> count(n, 0);
  std::vector<double> area(n, 0);
  std::vector<Eigen::AlignedBox3d> box(n);
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const int g = mesh.group_of_triangle[t];
    if (g < 0 || static_cast<std::size_t>(g) >= n) continue;
    ++count[g];
    area[g] += mesh.triangle_area_mm2(static_cast<int>(t));
    for (int k = 0; k < 3; ++k) box[g].extend(mesh.vertices_mm[mesh.triangles[t][k]]);
  }
  std::size_t width = 5;
  for (const auto& g : mesh.group_names) width = std::max(width, g.size());
  std::string out = fmt::format("{:<{}} {:>9} {:>12}  {}\n", "group", width, "triangles", "area_mm2",
                                "bounding box min .. max (mm)");
  for (std::size_t g = 0; g < n; ++g) {
    if (count[g] == 0) {
      out += fmt::format("{:<{}} {:>9} {:>12}  -\n", mesh.group_names[g], width, 0, "0");
      continue;
    }
    const auto& lo = box[g].min();
    const auto& hi = box[g].max();
    out += fmt::format("{:<{}} {:>9} {:>12.6g}  [{:.4f}, {:.4f}, {:.4f}] .. [{:.4f}, {:.4f}, {:.4f}]\n",
                       mesh.group_names[g], width, count[g], area[g], lo.x(), lo.y(), lo.z(), hi.x(), hi.y(), hi.z());
  }
  return out;
}

}  // namespace lts::sim
