// STEP/IGES import and part units (sim/src/cad_import.cpp, DESIGN.md "CAD import and units") on
// real CAD files nobody in this project wrote. References: OpenCASCADE's exact B-rep volume and
// area (BRepGProp, through the plain STEPControl_Reader / IGESControl_Reader, not the XCAF path
// under test), and for glTF the assimp mesh with the glTF specification's metres and +Y up.
#include <doctest/doctest.h>

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <BRepAlgoAPI_Fuse.hxx>
#include <BRepGProp.hxx>
#include <BRepTools.hxx>
#include <BRep_Builder.hxx>
#include <BRepPrimAPI_MakeBox.hxx>
#include <BRepPrimAPI_MakeCylinder.hxx>
#include <GProp_GProps.hxx>
#include <IGESControl_Reader.hxx>
#include <Interface_Static.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <Message_Printer.hxx>
#include <STEPControl_Reader.hxx>
#include <STEPControl_Writer.hxx>
#include <TopExp.hxx>
#include <TopTools_IndexedMapOfShape.hxx>

#include "lts/sim/cad_import.hpp"
#include "lts/sim/memory.hpp"
#include "lts/sim/mesh.hpp"
#include "lts/sim/output.hpp"
#include "scan_fixture.hpp"

namespace fs = std::filesystem;
using namespace lts;

namespace {

const std::string kScrew = "/usr/share/opencascade/data/step/screw.step";
const std::string kLinkrods = "/usr/share/opencascade/data/step/linkrods.step";
const std::string kHammer = "/usr/share/opencascade/data/iges/hammer.iges";
const std::string kComponent8 = "/usr/share/doc/gmsh-doc/doc/gmsh/demos/boolean/component8.step.gz";
const std::string kBoxGltf = "/usr/share/assimp/models/glTF2/BoxTextured-glTF/BoxTextured.gltf";

// Signed volume of a triangle mesh (divergence theorem): positive when it is closed and its
// triangles run counter-clockwise seen from outside.
double signed_volume_mm3(const sim::Mesh& m) {
  double v = 0;
  for (const auto& t : m.triangles)
    v += m.vertices_mm[t[0]].dot(m.vertices_mm[t[1]].cross(m.vertices_mm[t[2]])) / 6.0;
  return v;
}

double area_mm2(const sim::Mesh& m) {
  double a = 0;
  for (int t = 0; t < static_cast<int>(m.triangles.size()); ++t) a += m.triangle_area_mm2(t);
  return a;
}

// Edges of the mesh, its vertices welded where their coordinates are equal (the faces of a shell
// share their edges' nodes, bit for bit), that are not used by exactly two triangles running
// opposite ways: 0 for a closed, consistently oriented surface.
int bad_edges(const sim::Mesh& m) {
  std::map<std::array<double, 3>, int> id;
  std::vector<int> weld(m.vertices_mm.size());
  for (std::size_t i = 0; i < m.vertices_mm.size(); ++i) {
    const auto& v = m.vertices_mm[i];
    weld[i] = id.emplace(std::array<double, 3>{v.x(), v.y(), v.z()}, static_cast<int>(id.size())).first->second;
  }
  std::map<std::pair<int, int>, int> directed;
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) {
      const int a = weld[t[k]], b = weld[t[(k + 1) % 3]];
      if (a != b) ++directed[{a, b}];
    }
  int bad = 0;
  for (const auto& [e, n] : directed) {
    const auto back = directed.find({e.second, e.first});
    bad += n != 1 || back == directed.end() || back->second != 1;
  }
  return bad;
}

struct Exact {
  double volume_mm3 = 0, area_mm2 = 0;
  int faces = 0;
};

// The B-rep's own properties, read with OCCT's plain reader (mm: OCCT converts on transfer).
Exact exact_step(const std::string& file) {
  Interface_Static::SetCVal("xstep.cascade.unit", "MM");
  STEPControl_Reader r;
  REQUIRE(r.ReadFile(file.c_str()) == IFSelect_RetDone);
  r.TransferRoots();
  const TopoDS_Shape s = r.OneShape();
  GProp_GProps vp, sp;
  BRepGProp::VolumeProperties(s, vp);
  BRepGProp::SurfaceProperties(s, sp);
  TopTools_IndexedMapOfShape faces;
  TopExp::MapShapes(s, TopAbs_FACE, faces);
  return {vp.Mass(), sp.Mass(), faces.Extent()};
}

// A STEP file's text with every 3D CARTESIAN_POINT moved by D, written with 17 digits: a rigid
// translation of the part (vertices, axis placements, B-spline control points). The 2D points of
// pcurves (in a surface's parameter space, relative to the surface) are left as they are.
// Entities named in `keep` ("#12") stay where they are.
std::string moved_step(const std::string& text, const Eigen::Vector3d& D, int* moved,
                       const std::vector<std::string>& keep = {}) {
  std::string out;
  std::size_t at = 0;
  *moved = 0;
  for (;;) {
    const std::size_t hit = text.find("CARTESIAN_POINT", at);
    if (hit == std::string::npos) break;
    const std::size_t line = text.rfind('\n', hit) + 1;
    const std::string id = text.substr(line, text.find(' ', line) - line);
    if (std::find(keep.begin(), keep.end(), id) != keep.end()) {
      out += text.substr(at, hit + 15 - at);
      at = hit + 15;
      continue;
    }
    // CARTESIAN_POINT('name',(x,y,z)): the list after the quoted name.
    std::size_t q = text.find('\'', hit);
    q = text.find('\'', q + 1);
    const std::size_t open = text.find('(', q), close = text.find(')', open);
    std::string list = text.substr(open + 1, close - open - 1);
    for (char& c : list)
      if (c == ',') c = ' ';
    std::istringstream in(list);
    std::vector<double> x;
    for (double v; in >> v;) x.push_back(v);
    out += text.substr(at, open + 1 - at);
    if (x.size() == 3) {
      char buf[120];
      std::snprintf(buf, sizeof buf, "%.17g,%.17g,%.17g", x[0] + D.x(), x[1] + D.y(), x[2] + D.z());
      out += buf;
      ++*moved;
    } else {
      out += text.substr(open + 1, close - open - 1);
    }
    at = close;
  }
  return out + text.substr(at);
}

bool installed(const std::string& f) {
  if (fs::exists(f)) return true;
  MESSAGE("not installed (scripts/install-deps.sh): " << f);
  return false;
}

// The largest distance from a vertex of `far` moved back by D to the nearest vertex of `near`, and
// the other way round (brute force): 0 when the two vertex sets are the same up to the move. The
// mesher may list a face's nodes in another order (Delabella does).
double vertex_set_distance_mm(const sim::Mesh& near, const sim::Mesh& far, const Eigen::Vector3d& D) {
  auto one_way = [](const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to, const Eigen::Vector3d& shift) {
    double worst = 0;
    for (const auto& p : from) {
      double best = 1e300;
      for (const auto& q : to) best = std::min(best, (p + shift - q).squaredNorm());
      worst = std::max(worst, best);
    }
    return std::sqrt(worst);
  };
  return std::max(one_way(far.vertices_mm, near.vertices_mm, -D), one_way(near.vertices_mm, far.vertices_mm, D));
}

// A scan of a part file (CAD or mesh) under the plate scene's camera and laser: the part placed by
// translate_mm (its top at Z = 10, centred, from the near copy's box `near`), the rig moved by the
// pass's offset_mm, the coverage target dropped (a CAD part has no group "top").
test::Run scan_part(const std::string& file, double deflection_mm, const Eigen::AlignedBox3d& near,
                   const Eigen::Vector3d& rig_offset_mm, Eigen::Vector3d* translate_mm) {
  const Eigen::Vector3d c = near.center();
  *translate_mm = Eigen::Vector3d(-c.x(), -c.y(), 10 - near.max().z());
  char part[600];
  std::snprintf(part, sizeof part, "mesh = \"%s\"\ndeflection_mm = %.17g\ntranslate_mm = [%.17g, %.17g, %.17g]\n",
                file.c_str(), deflection_mm, translate_mm->x(), translate_mm->y(), translate_mm->z());
  char offset[200];
  std::snprintf(offset, sizeof offset, "[%.17g, %.17g, %.17g]", rig_offset_mm.x(), rig_offset_mm.y(), rig_offset_mm.z());
  std::string sc = test::plate_scene(300, 30);
  sc.replace(sc.find("mesh = \"plate.obj\"\n"), 19, part);
  sc.replace(sc.find("[coverage]\ntarget = [\"top\"]\n"), 27, "");
  const std::string motion = "[motion]\nspeed_mm_s = 20\nframe_rate_hz = 100\nstart_mm = -20\nend_mm = 20\n";
  sc.replace(sc.find(motion), motion.size(),
             "[motion]\nframe_rate_hz = 100\n[[motion.pass]]\nspeed_mm_s = 20\nstart_mm = -20\nend_mm = 20\n"
             "offset_mm = " + std::string(offset) + "\n");
  return test::run_scene(test::scene_from(sc));
}

// Not on any float grid (0.0625 mm at 1e6 mm): a float round trip would move points by up to 0.03 mm.
const Eigen::Vector3d kFar(1000000.123456789, 999999.987654321, 1000000.3141592653);

}  // namespace

TEST_CASE("screw.step (occt-misc): one group per face, closed and outward, volume within deflection x area") {
  if (!installed(kScrew)) return;
  const Exact ex = exact_step(kScrew);
  for (double d : {0.05, 0.005}) {
    CAPTURE(d);
    sim::CadInfo info;
    const sim::Mesh m = sim::load_cad(kScrew, {d, 20}, &info);
    CHECK(info.format == "STEP");
    CHECK(info.solids == 1);
    CHECK(info.faces == ex.faces);
    CHECK(static_cast<int>(m.group_names.size()) == ex.faces);
    CHECK(m.group_names.front() == "the product name/face1");  // the file's PRODUCT name
    // Every tessellation point lies within d of the surface, so the enclosed volumes differ by at
    // most d x area; the signed volume is positive only if REVERSED faces were flipped.
    CHECK(std::abs(signed_volume_mm3(m) - ex.volume_mm3) <= d * ex.area_mm2);
    CHECK(std::abs(area_mm2(m) - ex.area_mm2) <= 0.02 * ex.area_mm2);
  }
}

TEST_CASE("a deflection too fine for the memory budget stops the mesher with an error naming it") {
  if (!installed(kScrew)) return;
  // screw.step at 0.0003 mm is about 106 k triangles, which OpenCASCADE's mesher builds with some
  // 40 MB more resident memory (bench_cad): a budget of 2 MB over what the process holds now must
  // stop it, a budget of 2 GB must not.
  sim::Tessellation tight{0.0003, 20};
  tight.max_resident_bytes = sim::resident_memory_bytes() + (std::size_t{2} << 20);
  tight.estimate_memory = false;  // the guard itself (the estimate before meshing would refuse it first)
  try {
    sim::load_cad(kScrew, tight);
    FAIL("the mesher was not stopped");
  } catch (const sim::InputError& e) {
    const std::string what = e.what();
    CHECK(what.find(kScrew) == 0);
    CHECK(what.find("deflection of 0.0003 mm was stopped") != std::string::npos);
    CHECK(what.find("--deflection") != std::string::npos);
  }
  sim::Tessellation roomy{0.0003, 20};
  roomy.max_resident_bytes = sim::resident_memory_bytes() + (std::size_t{2} << 30);
  CHECK(sim::load_cad(kScrew, roomy).triangles.size() > 100000);
}

TEST_CASE("the triangles estimated before meshing are within 0.4 to 3 of the mesher's on four occt-misc parts") {
  // bench_cad estimate (DESIGN.md "CAD import and units", the size pre-check): the ratios measured
  // are 0.47 (hammer.iges, 2 mm) to 2.85 (bottle.brep, 0.005 mm).
  struct Case {
    std::string file;
    double deflection_mm;
  };
  const std::vector<Case> cases = {{kScrew, 0.005}, {kHammer, 2}, {"/usr/share/opencascade/data/occ/bottle.brep", 0.005},
                                   {"/usr/share/opencascade/data/occ/CrankArm.brep", 0.02}};
  for (const auto& c : cases) {
    if (!installed(c.file)) continue;
    CAPTURE(c.file);
    sim::CadInfo info;
    const sim::Mesh m = sim::load_cad(c.file, sim::Tessellation{c.deflection_mm, 20}, &info);
    const double ratio = info.estimated_triangles / static_cast<double>(m.triangles.size());
    CHECK(ratio > 0.4);
    CHECK(ratio < 3.0);
  }
}

TEST_CASE("both 2D Delaunays (Watson, Delabella): closed where the B-rep shell is, volume within deflection x area") {
  struct Part {
    std::string file;
    double d;
  };
  const Part parts[] = {{kScrew, 0.05}, {kScrew, 0.005}, {kComponent8, 0.02}, {kLinkrods, 0.0055}};
  for (const auto& p : parts) {
    if (!installed(p.file)) continue;
    std::string plain = p.file;
    if (plain.size() > 3 && plain.compare(plain.size() - 3, 3, ".gz") == 0) {
      plain = (fs::temp_directory_path() / ("lts-test-both-" + std::to_string(::getpid()) + ".step")).string();
      REQUIRE(std::system(("gzip -dc '" + p.file + "' > '" + plain + "'").c_str()) == 0);
    }
    const Exact ex = exact_step(plain);
    if (plain != p.file) fs::remove(plain);
    for (bool delabella : {false, true}) {
      CAPTURE(p.file);
      CAPTURE(p.d);
      CAPTURE(delabella);
      sim::CadInfo info;
      const sim::Mesh m = sim::load_cad(p.file, {p.d, 20, true, delabella}, &info);
      CHECK(static_cast<int>(m.group_names.size()) == ex.faces);
      CHECK(bad_edges(m) == 0);
      // Every point of the tessellation within d of the surface: volumes within d x area.
      CHECK(std::abs(signed_volume_mm3(m) - ex.volume_mm3) <= p.d * ex.area_mm2);
      CHECK(std::abs(area_mm2(m) - ex.area_mm2) <= 0.02 * ex.area_mm2);
      MESSAGE(p.file << " d " << p.d << std::string(delabella ? " Delabella" : " Watson") << ": " << m.triangles.size()
                     << " triangles, volume " << signed_volume_mm3(m) << " of " << ex.volume_mm3 << ", area " << area_mm2(m)
                     << " of " << ex.area_mm2);
    }
  }
}

TEST_CASE("component8.step.gz (gmsh-doc): read through gzip, the file's millimetres, volume as the B-rep's") {
  if (!installed(kComponent8)) return;
  // The reference reads the decompressed copy.
  const fs::path plain = fs::temp_directory_path() / ("lts-test-component8-" + std::to_string(::getpid()) + ".step");
  REQUIRE(std::system(("gzip -dc '" + kComponent8 + "' > '" + plain.string() + "'").c_str()) == 0);
  const Exact ex = exact_step(plain.string());
  fs::remove(plain);
  sim::CadInfo info;
  const double d = 0.02;
  const sim::Mesh m = sim::load_cad(kComponent8, {d, 20}, &info);
  CHECK(lts::sim::is_cad_file(kComponent8));
  CHECK(info.file_unit == "millimetre");
  CHECK(info.mm_per_file_unit == 1.0);
  CHECK(static_cast<int>(m.group_names.size()) == ex.faces);
  CHECK(ex.volume_mm3 > 0);
  CHECK(std::abs(signed_volume_mm3(m) - ex.volume_mm3) <= d * ex.area_mm2);

  // --units in: the file's numbers read as inches, 25.4 x the file's millimetres. The deflection is
  // meant in the part so read: 25.4 d is the same chord of the file, so the same triangles.
  sim::PartReport mm, in;
  const sim::Mesh a = sim::load_part(kComponent8, {"", "", d}, &mm);
  const sim::Mesh b = sim::load_part(kComponent8, {"in", "", 25.4 * d}, &in);
  CHECK(mm.units == "file");
  CHECK(in.units == "in");
  REQUIRE(a.vertices_mm.size() == b.vertices_mm.size());
  CHECK((b.vertices_mm[7] - 25.4 * a.vertices_mm[7]).norm() <= 1e-9 * a.vertices_mm[7].norm());
  CHECK(in.size_mm.x() == doctest::Approx(25.4 * mm.size_mm.x()).epsilon(1e-12).scale(0));
  CHECK(mm.warning.empty());  // 37 mm
  CHECK(in.size_mm.maxCoeff() > 900);
}

TEST_CASE("hammer.iges (occt-misc): IGES surfaces, one group per face, area as the B-rep's") {
  if (!installed(kHammer)) return;
  Interface_Static::SetCVal("xstep.cascade.unit", "MM");
  IGESControl_Reader r;
  REQUIRE(r.ReadFile(kHammer.c_str()) == IFSelect_RetDone);
  r.TransferRoots();
  const TopoDS_Shape s = r.OneShape();
  GProp_GProps sp;
  BRepGProp::SurfaceProperties(s, sp);
  TopTools_IndexedMapOfShape faces;
  TopExp::MapShapes(s, TopAbs_FACE, faces);
  sim::CadInfo info;
  const sim::Mesh m = sim::load_cad(kHammer, {20, 20}, &info);  // coarse: the file's part is 38 m long
  CHECK(info.format == "IGES");
  CHECK(info.file_unit == "MM");
  CHECK(info.mm_per_file_unit == 1.0);  // units flag 2 (IGES 5.3 global parameter 14)
  CHECK(info.faces == faces.Extent());
  CHECK(static_cast<int>(m.group_names.size()) == faces.Extent());
  CHECK(std::abs(area_mm2(m) - sp.Mass()) <= 0.02 * sp.Mass());
  // 38 m in the file's own millimetres: the size warning names the unit.
  sim::PartReport rep;
  sim::load_part(kHammer, {"", "", 20}, &rep);
  CHECK(rep.size_mm.maxCoeff() > 5000);
  CHECK(rep.warning.find("larger than 5 m") != std::string::npos);
  // --units in: the file's numbers as inches, 25.4 x its millimetres (the same chord of the file:
  // the deflection is meant in inches-read millimetres).
  sim::PartReport in;
  sim::load_part(kHammer, {"in", "", 25.4 * 20}, &in);
  CHECK(in.size_mm.z() == doctest::Approx(25.4 * rep.size_mm.z()).epsilon(1e-12).scale(0));
}

TEST_CASE("OpenCASCADE's BREP (occt-misc bottle.brep, Draw's Piston.rle): one group per face, mm, volume within deflection x area") {
  // Before, .brep and .rle went to assimp ("No suitable reader found"): 42 of occt-misc's parts.
  for (const char* file : {"/usr/share/opencascade/data/occ/bottle.brep", "/usr/share/opencascade/data/occ/Piston.rle"}) {
    CAPTURE(file);
    if (!installed(file)) continue;
    // The reference: the same file through BRepTools::Read alone, OpenCASCADE's B-rep properties.
    TopoDS_Shape s;
    const BRep_Builder b;
    REQUIRE(BRepTools::Read(s, file, b));
    GProp_GProps vp, sp;
    BRepGProp::VolumeProperties(s, vp);
    BRepGProp::SurfaceProperties(s, sp);
    TopTools_IndexedMapOfShape faces;
    TopExp::MapShapes(s, TopAbs_FACE, faces);
    const double d = 0.05;
    sim::CadInfo info;
    const sim::Mesh m = sim::load_cad(file, {d, 20}, &info);
    CHECK(info.format == "BREP");
    CHECK(info.faces == faces.Extent());
    CHECK(static_cast<int>(m.group_names.size()) == faces.Extent());
    CHECK(m.group_names.front() == "solid1/face1");  // a BREP file names nothing
    CHECK(std::abs(signed_volume_mm3(m) - vp.Mass()) <= d * sp.Mass());
    CHECK(std::abs(area_mm2(m) - sp.Mass()) <= 0.02 * sp.Mass());
    // No unit in the file: mm, said so; --units still applies.
    sim::PartReport rep;
    sim::load_part(file, {"", "", d}, &rep);
    CHECK(rep.units == "mm");
    CHECK(rep.units_source == "format default");
    sim::PartReport in;
    sim::load_part(file, {"in", "", d}, &in);
    CHECK(in.size_mm.z() == doctest::Approx(25.4 * rep.size_mm.z()).epsilon(1e-9).scale(0));
  }
  // Not a BREP under the name: refused naming the file.
  const fs::path junk = fs::temp_directory_path() / ("lts-test-cad-junk-" + std::to_string(::getpid()) + ".brep");
  std::ofstream(junk) << "not a B-rep\n";
  std::string what = "no error";
  try {
    sim::load_mesh(junk);
  } catch (const sim::InputError& e) {
    what = e.what();
  }
  CHECK(what.rfind(junk.string() + ": cannot read the BREP file", 0) == 0);
  fs::remove(junk);
}

TEST_CASE("IFC (assimp-testmodels AC14-FZK-Haus.ifc): metres and +Y up as assimp gives them, a house of metres") {
  const std::string file = "/usr/share/assimp/models/IFC/AC14-FZK-Haus.ifc";
  if (!installed(file)) return;
  // The file says IFCSIUNIT(*,.LENGTHUNIT.,$,.METRE.) and puts its storeys at 0 and 2.7; assimp
  // gives metres with the height along +Y. Before, it was read as mm, Z-up: an 18 x 7.3 x 16 mm
  // part, under the size warning's 1 mm - 5 m, so nobody was told.
  sim::PartReport rep;
  const sim::Mesh m = sim::load_part(file, {}, &rep);
  CHECK(rep.units == "m");
  CHECK(rep.units_source == "format default");
  CHECK(rep.up == "y");
  CHECK(rep.size_mm.z() > 2700);   // above the upper storey's floor
  CHECK(rep.size_mm.z() < 10000);  // a two-storey house
  CHECK(rep.size_mm.x() > rep.size_mm.z());
  CHECK(rep.size_mm.y() > rep.size_mm.z());
  CHECK(rep.warning.find("larger than 5 m") != std::string::npos);
  // The same as saying so.
  sim::PartReport said;
  sim::load_part(file, {"m", "y", 0}, &said);
  CHECK(said.size_mm == rep.size_mm);
  CHECK(said.units_source == "given");
}

TEST_CASE("glTF: metres and +Y up by the specification, x_part = 1000 (x, -z, y)") {
  if (!installed(kBoxGltf)) return;
  const sim::Mesh raw = sim::load_mesh(kBoxGltf);
  sim::PartReport rep;
  const sim::Mesh m = sim::load_part(kBoxGltf, {}, &rep);
  CHECK(rep.units == "m");
  CHECK(rep.up == "y");
  REQUIRE(raw.vertices_mm.size() == m.vertices_mm.size());
  for (std::size_t i = 0; i < raw.vertices_mm.size(); ++i) {
    const Eigen::Vector3d& p = raw.vertices_mm[i];
    CHECK((m.vertices_mm[i] - 1000.0 * Eigen::Vector3d(p.x(), -p.z(), p.y())).norm() <= 1e-9);
  }
  // Said by the user: mm and Z-up leave it as read.
  const sim::Mesh same = sim::load_part(kBoxGltf, {"mm", "z", 0});
  CHECK(same.vertices_mm[3] == raw.vertices_mm[3]);
}

TEST_CASE("refused CAD inputs name the file: no shapes, not STEP, missing") {
  const fs::path dir = fs::temp_directory_path() / ("lts-test-cad-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path empty = dir / "empty.step";
  std::ofstream(empty) << "ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION((''),'2;1');\nFILE_NAME('e','',(''),(''),'','','');\n"
                          "FILE_SCHEMA(('AUTOMOTIVE_DESIGN'));\nENDSEC;\nDATA;\nENDSEC;\nEND-ISO-10303-21;\n";
  const fs::path junk = dir / "junk.igs";
  std::ofstream(junk) << "not an IGES file\n";
  auto message = [](const fs::path& p) {
    try {
      sim::load_mesh(p);
    } catch (const sim::InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string e1 = message(empty), e2 = message(junk), e3 = message(dir / "missing.stp");
  CHECK(e1 == empty.string() + ": the STEP file has no shapes");
  CHECK(e2.rfind(junk.string() + ": ", 0) == 0);
  CHECK(e3 == (dir / "missing.stp").string() + ": cannot open the CAD file");
  fs::remove_all(dir);
}

TEST_CASE("scene: units, up and deflection_mm round-trip through scene_to_toml") {
  sim::Scene s = test::scene_from(test::plate_scene(300, 30));
  s.part_units = {"in", "y", 0.25};
  s.fixtures.push_back({"plate.obj", {"cm", "", 0}, {}});
  const sim::Scene back = test::scene_from(sim::scene_to_toml(s));
  CHECK(back.part_units.units == "in");
  CHECK(back.part_units.up == "y");
  CHECK(back.part_units.deflection_mm == 0.25);
  REQUIRE(back.fixtures.size() == 1);
  CHECK(back.fixtures[0].units.units == "cm");
  CHECK(back.fixtures[0].units.up.empty());
  CHECK_THROWS_WITH_AS(test::scene_from("[part]\nmesh = \"plate.obj\"\nunits = \"ft\"\n"),
                       doctest::Contains("inline.toml:3: [part] 'units' must be mm, cm, m or in"), sim::InputError);
}

TEST_CASE("[part] scale = 2: measured points in mm (twice the file's numbers), as their header says") {
  // examples/plate.obj's top face is at Z = 10 in the file. Scaled by 2 it is at 20 mm; the camera
  // looks at Z = 20. Before the fix points.ply divided by the scale (Z = 10, the file's units).
  std::string text = test::plate_scene(300, 30);
  text.replace(text.find("target_mm = [0, 0, 10]"), 22, "target_mm = [0, 0, 20]");
  text.replace(text.find("mesh = \"plate.obj\"\n"), 19, "mesh = \"plate.obj\"\nscale = 2.0\n");
  const sim::Scene scene = test::scene_from(text);
  const test::Run r = test::run_scene(scene);
  const auto& p = r.prepared;
  const auto measured = p.simulator->measure(r.result, p.cameras, p.laser, p.trajectory, scene.noise, 1);
  REQUIRE(measured.size() > 100);
  double zmax = 0;
  for (const auto& q : measured) zmax = std::max(zmax, q.part_mm.z());
  CHECK(zmax == doctest::Approx(20.0).epsilon(1e-6).scale(0));
}

TEST_CASE("screw.step moved by 1e6 mm in the file: the same vertices within 1e-6 mm, and its scan as its own tessellation's at the origin") {
  if (!installed(kScrew)) return;
  const Eigen::Vector3d D = kFar;
  std::ifstream in(kScrew);
  std::stringstream text;
  text << in.rdbuf();
  int moved = 0;
  const std::string far_text = moved_step(text.str(), D, &moved);
  CHECK(moved == 120);  // of its 788 CARTESIAN_POINTs, 668 are 2D (counted with a Python regular expression)
  const fs::path dir = fs::temp_directory_path() / ("lts-test-cad-far-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path far_path = dir / "screw_far.step";
  std::ofstream(far_path) << far_text;

  // The mesh: the same vertices, each moved by exactly D (to 1e-6 mm).
  const double d = 0.05;
  const sim::Mesh a = sim::load_cad(kScrew, {d, 20});
  const sim::Mesh b = sim::load_cad(far_path, {d, 20});
  REQUIRE(b.triangles.size() == a.triangles.size());
  REQUIRE(b.vertices_mm.size() == a.vertices_mm.size());
  CHECK(b.group_names == a.group_names);
  const double worst_vertex = vertex_set_distance_mm(a, b, D);
  MESSAGE("vertices, far - D against near: " << worst_vertex << " mm");
  CHECK(worst_vertex < 1e-6);
  // OpenCASCADE's mesher connects those vertices differently at 1e6 mm (1 293 of 1 462 triangles
  // differ by index with Delabella, 881 of 1 456 with Watson: its Delaunay's choices among
  // near-cocircular nodes follow the coordinates' last bits, which two placements cannot share): two valid tessellations within d of the
  // surface. Moved by only (0.12, -0.012, 0.31) mm, 796 of 1 456 differ too (Watson); meshing a
  // copy moved near the origin still left 785-829 (DESIGN.md "Far from the origin"). Counted here.
  int rewired = 0;
  for (std::size_t t = 0; t < a.triangles.size(); ++t) rewired += b.triangles[t] != a.triangles[t];
  MESSAGE("triangles listed or connected differently at 1e6 mm: " << rewired << " of " << a.triangles.size());

  // The scan: the screw's top under the plate scene's camera; the far file's rig moved by D.
  Eigen::Vector3d ta, tb;
  const auto run_a = scan_part(kScrew, d, a.bounds(), Eigen::Vector3d::Zero(), &ta);
  const auto run_b = scan_part(far_path.string(), d, a.bounds(), -D, &tb);
  const auto& pa = run_a.result.observations;
  const auto& pb = run_b.result.observations;
  REQUIRE(pa.size() > 1000);
  REQUIRE(pb.size() == pa.size());
  // What 1e-6 mm protects there: the far tessellation, written as an ASCII OBJ moved back by D
  // (17 digits) and scanned near the origin, gives the far STEP part's points, moved by D, within
  // 1e-6 mm: from the tessellation to the points nothing rounds to float at 1e6 mm (a float would
  // move them by up to 0.03 mm). With the vertices above, that covers the file to the points.
  std::string obj;
  for (const auto& v : b.vertices_mm) {
    char buf[120];
    const Eigen::Vector3d p = v - D;
    std::snprintf(buf, sizeof buf, "v %.17g %.17g %.17g\n", p.x(), p.y(), p.z());
    obj += buf;
  }
  for (const auto& t : b.triangles) obj += "f " + std::to_string(t[0] + 1) + " " + std::to_string(t[1] + 1) + " " + std::to_string(t[2] + 1) + "\n";
  const fs::path obj_path = dir / "screw_far_tessellation_at_origin.obj";
  std::ofstream(obj_path) << obj;
  Eigen::Vector3d tc;
  const auto run_c = scan_part(obj_path.string(), d, a.bounds(), Eigen::Vector3d::Zero(), &tc);
  fs::remove_all(dir);
  const auto& pc = run_c.result.observations;
  REQUIRE(pc.size() == pb.size());
  double worst_same = 0;
  for (std::size_t i = 0; i < pb.size(); ++i)
    worst_same = std::max(worst_same, (pb[i].ideal_table - D - pc[i].ideal_table).norm());
  MESSAGE("far STEP - D - its tessellation as OBJ at the origin: " << worst_same << " mm");
  CHECK(worst_same < 1e-6);
  // Between the two placements the points differ only by the two tessellations' diagonals, each
  // within d of the surface: measured 7.9e-4 mm, bounded by 2 d.
  double worst = 0;
  for (std::size_t i = 0; i < pa.size(); ++i) worst = std::max(worst, (pb[i].ideal_table - D - pa[i].ideal_table).norm());
  MESSAGE("scanned points, far - D - near: " << worst << " mm");
  CHECK(worst < 2 * d);
  CHECK(worst < 2e-3);
}

TEST_CASE("a STEP part written at the origin and moved by 1e6 mm: the same scanned points within 1e-6 mm") {
  // A 40 x 30 x 10 mm block with a half-cylinder boss (radius 8 mm, axis along X on its top face),
  // written by OpenCASCADE's STEPControl_Writer, then every 3D point moved by D in the text as for
  // screw.step. Its tessellation is one surface whichever way the mesher connects its nodes: the
  // planar faces' triangles lie in their planes, and the boss's nodes sit on rows along its
  // straight rulings (the box's edges and the cylinder's seam run along X), so each quad of four
  // nodes is a planar rectangle whichever diagonal splits it. So the scans of the two placements
  // must agree to the rounding of double at 1e6 mm (1.2e-10 mm), and 1e-6 mm is a test of the
  // whole chain: STEP text, OpenCASCADE, the Mesh, placing, tracing, triangulating.
  const fs::path dir = fs::temp_directory_path() / ("lts-test-cad-block-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path near_path = dir / "block.step", far_path = dir / "block_far.step";
  {
    const TopoDS_Shape box = BRepPrimAPI_MakeBox(gp_Pnt(-20, -15, 0), 40, 30, 10).Shape();
    const TopoDS_Shape boss = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(-20, 0, 10), gp_Dir(1, 0, 0)), 8, 40).Shape();
    BRepAlgoAPI_Fuse fuse(box, boss);
    REQUIRE(fuse.IsDone());
    Message::DefaultMessenger()->RemovePrinters(STANDARD_TYPE(Message_Printer));  // its log on stdout
    STEPControl_Writer w;
    REQUIRE(w.Transfer(fuse.Shape(), STEPControl_AsIs) == IFSelect_RetDone);
    REQUIRE(w.Write(near_path.c_str()) == IFSelect_RetDone);
  }
  std::ifstream in(near_path);
  std::stringstream text;
  text << in.rdbuf();
  // The representation's own frame (the AXIS2_PLACEMENT_3D among its items) stays: OpenCASCADE
  // places the shapes by it, so moving it too would move the part by 2 D.
  const std::string step = text.str();
  auto ref_after = [&](const std::string& key, int which) {  // the which-th #id after key
    std::size_t k = step.find(key);
    REQUIRE(k != std::string::npos);
    for (int i = 0; i <= which; ++i) k = step.find('#', k + 1);
    return step.substr(k, step.find_first_of(",)", k) - k);
  };
  const std::string frame = ref_after(ref_after("ADVANCED_BREP_SHAPE_REPRESENTATION(", 0) + " = AXIS2_PLACEMENT_3D(", 0);
  int moved = 0;
  std::ofstream(far_path) << moved_step(step, kFar, &moved, {frame});
  CHECK(frame == "#12");
  CHECK(moved > 10);
  const Exact ex = exact_step(near_path.string());
  // Half a cylinder on a block: 40 * 30 * 10 + pi 8^2 / 2 * 40 mm^3.
  CHECK(ex.volume_mm3 == doctest::Approx(12000 + M_PI * 64 / 2 * 40).epsilon(1e-9).scale(0));

  const double d = 0.01;
  const sim::Mesh a = sim::load_cad(near_path, {d, 20});
  const sim::Mesh b = sim::load_cad(far_path, {d, 20});
  CHECK(std::abs(signed_volume_mm3(a) - ex.volume_mm3) <= d * ex.area_mm2);
  REQUIRE(b.vertices_mm.size() == a.vertices_mm.size());
  REQUIRE(b.triangles.size() == a.triangles.size());
  CHECK(vertex_set_distance_mm(a, b, kFar) < 1e-6);
  int rewired = 0;
  for (std::size_t t = 0; t < a.triangles.size(); ++t) rewired += b.triangles[t] != a.triangles[t];
  MESSAGE("block: triangles listed or connected differently at 1e6 mm: " << rewired << " of " << a.triangles.size());

  Eigen::Vector3d ta, tb;
  const auto run_a = scan_part(near_path.string(), d, a.bounds(), Eigen::Vector3d::Zero(), &ta);
  const auto run_b = scan_part(far_path.string(), d, a.bounds(), -kFar, &tb);
  fs::remove_all(dir);
  const auto& pa = run_a.result.observations;
  const auto& pb = run_b.result.observations;
  REQUIRE(pa.size() > 1000);
  REQUIRE(pb.size() == pa.size());
  // Points on the boss (off its top plane Z = 10 + 8 and off the block's Z = 10), in the part frame.
  int on_boss = 0;
  for (const auto& o : pa) {
    const double z = o.ideal_table.z() - ta.z();
    on_boss += z > 10.01 && z < 17.99;
  }
  MESSAGE("block: " << pa.size() << " points, " << on_boss << " on the curved boss");
  CHECK(on_boss > 300);
  double worst = 0;
  for (std::size_t i = 0; i < pa.size(); ++i) worst = std::max(worst, (pb[i].ideal_table - kFar - pa[i].ideal_table).norm());
  MESSAGE("block: scanned points, far - D - near: " << worst << " mm");
  CHECK(worst < 1e-6);
}
