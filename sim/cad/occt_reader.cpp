// liblts_cad.so: STEP and IGES import with OpenCASCADE 7.6 (XCAF documents for product names),
// tessellated by BRepMesh_IncrementalMesh (DESIGN.md "CAD import and units"). A module that
// sim/src/cad_import.cpp loads with dlopen on the first CAD file: OpenCASCADE's 60 shared
// libraries (with its visualisation toolkits, which TKXCAF needs) cost seconds of start-up and
// 30 MB when linked into every program, and most runs read no CAD file.
#include "lts/sim/cad_import.hpp"

#include "file_names.hpp"
#include "resident.hpp"

#include <zlib.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <unistd.h>

#include <fmt/format.h>

#include <BRepAdaptor_Surface.hxx>
#include <BRepBndLib.hxx>
#include <BRepGProp.hxx>
#include <BRepLProp_SLProps.hxx>
#include <BRepMesh_IncrementalMesh.hxx>
#include <Bnd_Box.hxx>
#include <GProp_GProps.hxx>
#include <BRepTools.hxx>
#include <BRep_Builder.hxx>
#include <BRep_Tool.hxx>
#include <IGESCAFControl_Reader.hxx>
#include <IGESData_IGESModel.hxx>
#include <IMeshTools_Parameters.hxx>
#include <Interface_Static.hxx>
#include <Message.hxx>
#include <Message_ProgressIndicator.hxx>
#include <Message_Messenger.hxx>
#include <Poly_Triangulation.hxx>
#include <STEPCAFControl_Reader.hxx>
#include <Standard_Failure.hxx>
#include <STEPControl_Reader.hxx>
#include <TColStd_SequenceOfAsciiString.hxx>
#include <TDF_LabelSequence.hxx>
#include <TDataStd_Name.hxx>
#include <TDocStd_Document.hxx>
#include <TopExp.hxx>
#include <TopExp_Explorer.hxx>
#include <TopTools_IndexedMapOfShape.hxx>
#include <TopoDS.hxx>
#include <TopoDS_Compound.hxx>
#include <TopoDS_Face.hxx>
#include <XCAFApp_Application.hxx>
#include <XCAFDoc_DocumentTool.hxx>
#include <XCAFDoc_ShapeTool.hxx>

namespace lts::sim {
namespace {

using cad_detail::format_extension;
using cad_detail::is_brep_ext;
using cad_detail::is_iges_ext;
using cad_detail::is_step_ext;
using cad_detail::lower;

bool is_gz(const std::filesystem::path& path) { return lower(path.extension().string()) == ".gz"; }


// A gzipped file's content (zlib reads plain files through too). Refuses more than 2 GB.
std::string gunzip(const std::filesystem::path& path, const std::string& name) {
  gzFile f = gzopen(path.c_str(), "rb");
  if (!f) throw InputError(fmt::format("{}: cannot open the CAD file", name));
  std::string out;
  char buf[1 << 16];
  for (;;) {
    const int n = gzread(f, buf, sizeof buf);
    if (n < 0) {
      int code = 0;
      const std::string why = gzerror(f, &code);
      gzclose(f);
      throw InputError(fmt::format("{}: cannot decompress: {}", name, why));
    }
    if (n == 0) break;
    out.append(buf, static_cast<std::size_t>(n));
    if (out.size() > (std::size_t{2} << 30)) {
      gzclose(f);
      throw InputError(fmt::format("{}: more than 2 GB once decompressed", name));
    }
  }
  gzclose(f);
  return out;
}

// A temporary copy for readers that take only a file name (IGES); removed when it goes out of scope.
struct TempFile {
  std::filesystem::path path;
  TempFile(const std::string& content, const std::string& ext) {
    static std::atomic<int> counter{0};
    path = std::filesystem::temp_directory_path() /
           fmt::format("lts-cad-{}-{}{}", static_cast<long>(::getpid()), counter++, ext);
    std::ofstream out(path, std::ios::binary);
    out << content;
    if (!out) {
      std::error_code ec;
      std::filesystem::remove(path, ec);
      throw InputError(fmt::format("{}: cannot write a temporary file", path.string()));
    }
  }
  ~TempFile() {
    std::error_code ec;
    std::filesystem::remove(path, ec);
  }
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;
};

std::string label_name(const TDF_Label& label) {
  Handle(TDataStd_Name) n;
  if (!label.FindAttribute(TDataStd_Name::GetID(), n)) return {};
  std::string s = TCollection_AsciiString(n->Get()).ToCString();
  // Names become group names, which coverage targets list comma separated: no commas or slashes.
  for (char& c : s)
    if (c == ',' || c == '/' || static_cast<unsigned char>(c) < 0x20) c = '_';
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

// mm per unit of the STEP file's length unit as OCCT names it ("MM", "INCH", "M", ...).
double mm_per_occt_unit(const std::string& u) {
  const std::string s = lower(u);
  if (s == "mm" || s == "millimetre" || s == "millimeter") return 1;
  if (s == "cm" || s == "centimetre" || s == "centimeter") return 10;
  if (s == "m" || s == "metre" || s == "meter") return 1000;
  if (s == "inch" || s == "in") return 25.4;
  if (s == "foot" || s == "ft") return 304.8;
  if (s == "um" || s == "micron" || s == "micrometre") return 1e-3;
  if (s == "km") return 1e6;
  if (s == "mil") return 0.0254;
  return 0;  // unknown to us (OCCT still converted it)
}

// Appends the tessellated faces of `shape` (located in the part frame) to mesh, one group per face.
class MeshBuilder {
 public:
  MeshBuilder(Mesh& mesh, CadInfo& info) : mesh_(mesh), info_(info) {}

  void add_product(const TopoDS_Shape& shape, std::string product) {
    const bool unnamed = product.empty();
    // A product name met twice (two instances of one part) gets "#2", "#3", ...
    if (!unnamed) {
      const int seen = ++names_[product];
      if (seen > 1) product += fmt::format("#{}", seen);
    }
    TopTools_IndexedMapOfShape solids;
    TopExp::MapShapes(shape, TopAbs_SOLID, solids);
    for (int j = 1; j <= solids.Extent(); ++j) {
      ++info_.solids;
      std::string prefix;
      if (unnamed)
        prefix = fmt::format("solid{}/", ++unnamed_solids_);
      else
        prefix = solids.Extent() == 1 ? product + "/" : fmt::format("{}/solid{}/", product, j);
      add_faces(solids(j), prefix);
    }
    // Faces in no solid (IGES surfaces, open shells).
    TopoDS_Compound sheets;
    BRep_Builder b;
    b.MakeCompound(sheets);
    bool any = false;
    for (TopExp_Explorer e(shape, TopAbs_FACE, TopAbs_SOLID); e.More(); e.Next()) {
      b.Add(sheets, e.Current());
      any = true;
    }
    if (any) add_faces(sheets, unnamed ? fmt::format("sheet{}/", ++unnamed_sheets_) : product + "/sheet/");
  }

 private:
  void add_faces(const TopoDS_Shape& s, const std::string& prefix) {
    TopTools_IndexedMapOfShape faces;
    TopExp::MapShapes(s, TopAbs_FACE, faces);
    for (int k = 1; k <= faces.Extent(); ++k) {
      const TopoDS_Face& face = TopoDS::Face(faces(k));
      ++info_.faces;
      TopLoc_Location loc;
      const Handle(Poly_Triangulation) tri = BRep_Tool::Triangulation(face, loc);
      if (tri.IsNull() || tri->NbTriangles() == 0) continue;  // counted by the caller
      const gp_Trsf T = loc.Transformation();
      const int gid = static_cast<int>(mesh_.group_names.size());
      mesh_.group_names.push_back(fmt::format("{}face{}", prefix, k));
      const int base = static_cast<int>(mesh_.vertices_mm.size());
      for (int i = 1; i <= tri->NbNodes(); ++i) {
        const gp_Pnt p = tri->Node(i).Transformed(T);
        mesh_.vertices_mm.emplace_back(p.X(), p.Y(), p.Z());
      }
      // Poly_Triangulation's triangles run counter-clockwise about the surface normal; a face
      // used REVERSED in its shell has its outward side opposite to that normal.
      const bool reversed = face.Orientation() == TopAbs_REVERSED;
      for (int t = 1; t <= tri->NbTriangles(); ++t) {
        int a, bb, c;
        tri->Triangle(t).Get(a, bb, c);
        if (reversed) std::swap(bb, c);
        mesh_.triangles.emplace_back(base + a - 1, base + bb - 1, base + c - 1);
        mesh_.group_of_triangle.push_back(gid);
      }
    }
  }

  Mesh& mesh_;
  CadInfo& info_;
  std::map<std::string, int> names_;
  int unnamed_solids_ = 0, unnamed_sheets_ = 0;
};

// Walks the XCAF assembly tree: assemblies into their components, each simple shape (a product)
// with its accumulated location.
void visit(const Handle(XCAFDoc_ShapeTool)& st, const TDF_Label& label, const TopLoc_Location& parent,
           const std::string& instance_name, MeshBuilder& builder, std::vector<TopoDS_Shape>& to_mesh, bool collect) {
  TDF_Label ref = label;
  TopLoc_Location loc = parent;
  if (XCAFDoc_ShapeTool::IsReference(label)) {
    XCAFDoc_ShapeTool::GetReferredShape(label, ref);
    loc = parent * XCAFDoc_ShapeTool::GetLocation(label);
  }
  std::string name = label_name(ref);
  if (name.empty()) name = instance_name;
  if (XCAFDoc_ShapeTool::IsAssembly(ref)) {
    TDF_LabelSequence comps;
    XCAFDoc_ShapeTool::GetComponents(ref, comps);
    for (int i = 1; i <= comps.Length(); ++i) visit(st, comps(i), loc, label_name(comps(i)), builder, to_mesh, collect);
    return;
  }
  const TopoDS_Shape shape = XCAFDoc_ShapeTool::GetShape(ref);
  if (shape.IsNull()) return;
  if (collect)
    to_mesh.push_back(shape);  // tessellated in its own frame: instances share it
  else
    builder.add_product(shape.Moved(loc), name);
}

// The triangles BRepMesh_IncrementalMesh will make at chordal deflection d and angular limit
// theta, estimated from the B-rep before meshing (DESIGN.md "CAD import and units", the size
// pre-check). A chord h on a curve of radius R = 1/k deviates from it by the sagitta h^2 k/8, so
// the mesher's edge is h = min(sqrt(8 d / k), theta / k); equilateral triangles of edge h cover a
// face of area A (BRepGProp::SurfaceProperties) in A (4/sqrt(3)) <1/h^2>, 1/h^2 = max(k/(8d),
// k^2/theta^2) averaged over the face (an 8 x 8 grid of its parameter box, weighted by the area
// element; k the larger principal curvature, BRepLProp_SLProps) and h no longer than the face's
// box; a spline face at least two triangles per span of its control net. A planar face is meshed
// from its boundary only: a fan of about one triangle per boundary node, its box's perimeter over
// the edge h of a circle of the face's size. Checked against the mesher's counts on occt-misc parts
// (DESIGN.md table). Written here: OpenCASCADE has no estimate of its mesher's output.
double estimate_triangles(const std::vector<TopoDS_Shape>& shapes, double d, double theta, Bnd_Box& all) {
  double n = 0;
  for (const auto& s : shapes) {
    BRepBndLib::Add(s, all, Standard_False);
    for (TopExp_Explorer e(s, TopAbs_FACE); e.More(); e.Next()) {
      const TopoDS_Face& f = TopoDS::Face(e.Current());
      Bnd_Box fb;
      BRepBndLib::Add(f, fb, Standard_False);
      if (fb.IsVoid()) continue;
      double x0, y0, z0, x1, y1, z1;
      fb.Get(x0, y0, z0, x1, y1, z1);
      double side[3] = {x1 - x0, y1 - y0, z1 - z0};
      std::sort(side, side + 3);
      const BRepAdaptor_Surface surf(f, Standard_True);
      if (surf.GetType() == GeomAbs_Plane || side[0] <= 1e-9 * side[2]) {
        const double r = side[2] / 2;
        const double h = std::min(std::sqrt(8 * r * d), r * theta);
        n += std::max(2.0, 2 * (side[1] + side[2]) / std::max(h, 1e-12));
        continue;
      }
      GProp_GProps g;
      BRepGProp::SurfaceProperties(f, g);
      const double area = std::abs(g.Mass());
      double u0, u1, v0, v1;
      BRepTools::UVBounds(f, u0, u1, v0, v1);
      // The edge the deflection and the angular limit allow across a curvature k, at most the face.
      auto edge = [&](double k) {
        return k > 0 ? std::min({std::sqrt(8 * d / k), theta / k, side[2]}) : side[2];
      };
      double sum = 0, weight = 0;
      BRepLProp_SLProps p(surf, 2, 1e-9);
      constexpr int kGrid = 8;
      for (int i = 0; i < kGrid; ++i)
        for (int j = 0; j < kGrid; ++j) {
          p.SetParameters(u0 + (i + 0.5) * (u1 - u0) / kGrid, v0 + (j + 0.5) * (v1 - v0) / kGrid);
          const double w = p.D1U().Crossed(p.D1V()).Magnitude();
          if (!(w > 0)) continue;
          double k1 = 0, k2 = 0;
          if (p.IsCurvatureDefined()) k1 = std::abs(p.MaxCurvature()), k2 = std::abs(p.MinCurvature());
          const double h = edge(std::max(k1, k2));
          sum += w / (h * h);
          weight += w;
        }
      const double inv_h2 = weight > 0 ? sum / weight : 1 / (side[2] * side[2]);
      // Pairs of equilateral triangles of edge h (area sqrt(3)/4 h^2 each); a spline face at least
      // one pair per span of its control net (the mesher follows it).
      double cells = area * inv_h2 * 2 / std::sqrt(3.0);
      if (surf.GetType() == GeomAbs_BSplineSurface || surf.GetType() == GeomAbs_BezierSurface)
        cells = std::max(cells, double(surf.NbUPoles() - 1) * double(surf.NbVPoles() - 1));
      n += std::max(2.0, 2 * cells);
    }
  }
  return n;
}

// Resident bytes per triangle while OpenCASCADE meshes (its data structures, the Poly_Triangulation
// it keeps, the Mesh built from it), the largest of bench_cad's peaks: hammer.iges 0.58 kB at
// 90 k triangles, terrain.brep 1.1 kB at 404 k (DESIGN.md "CAD import and units").
constexpr double kMeshBytesPerTriangle = 1100;

// Breaks the mesher (OpenCASCADE polls UserBreak between its steps, from its worker threads too)
// once the resident memory passes a limit; reads /proc at most every 20 ms.
class MemoryGuard : public Message_ProgressIndicator {
 public:
  explicit MemoryGuard(std::size_t limit_bytes) : limit_(limit_bytes) {}
  Standard_Boolean UserBreak() override {
    if (limit_ == 0 || tripped_) return tripped_.load();
    const long long now = std::chrono::steady_clock::now().time_since_epoch().count();
    long long last = last_check_.load();
    if (now - last < 20'000'000 || !last_check_.compare_exchange_strong(last, now)) return false;
    const std::size_t r = cad_detail::resident_bytes();
    if (r > limit_) seen_ = r, tripped_ = true;
    return tripped_.load();
  }
  void Show(const Message_ProgressScope&, const Standard_Boolean) override {}
  bool tripped() const { return tripped_; }
  std::size_t seen() const { return seen_; }

 private:
  std::size_t limit_;
  std::atomic<bool> tripped_{false};
  std::atomic<std::size_t> seen_{0};
  std::atomic<long long> last_check_{0};
};

// Tessellates each distinct shape once, in its own frame (BRepMesh_IncrementalMesh, Watson for
// the faces Delabella leaves), at tess' deflection or 1e-3 of the part's diagonal. Throws
// InputError when the mesher passes tess.max_resident_bytes.
void tessellate(const std::vector<TopoDS_Shape>& shapes, const Tessellation& tess, double mm_per_given_unit,
                CadInfo& info, const std::string& name) {
  using Clock = std::chrono::steady_clock;
  // tess.deflection_mm is meant in the part as its caller reads it: where the user says the file's
  // numbers are in another unit (mm_per_given_unit > 0), OpenCASCADE's mm are that much larger or
  // smaller than the part's.
  const double mm_per_part_mm =
      mm_per_given_unit > 0 && info.mm_per_file_unit > 0 ? info.mm_per_file_unit / mm_per_given_unit : 1.0;
  double deflection = tess.deflection_mm * mm_per_part_mm;
  if (deflection == 0) {
    // Default: 1e-3 of the part's diagonal (the whole part's box, all shapes).
    Eigen::AlignedBox3d all;
    for (const auto& s : shapes)
      for (TopExp_Explorer e(s, TopAbs_VERTEX); e.More(); e.Next()) {
        const gp_Pnt p = BRep_Tool::Pnt(TopoDS::Vertex(e.Current()));
        all.extend(Eigen::Vector3d(p.X(), p.Y(), p.Z()));
      }
    deflection = all.isEmpty() ? 0.01 : std::max(1e-3 * all.diagonal().norm(), 1e-6);
  }
  // Before meshing: the size of the part and what meshing it at this deflection would take.
  {
    const auto tc = Clock::now();
    Bnd_Box box;
    const double n = estimate_triangles(shapes, deflection, tess.angle_deg * M_PI / 180.0, box);
    info.estimated_triangles = n;
    if (!box.IsVoid()) {
      double x0, y0, z0, x1, y1, z1;
      box.Get(x0, y0, z0, x1, y1, z1);
      info.brep_size_mm = Eigen::Vector3d(x1 - x0, y1 - y0, z1 - z0);
    }
    info.estimate_s = std::chrono::duration<double>(Clock::now() - tc).count();
    const double need = n * kMeshBytesPerTriangle;  // bytes
    const std::size_t now = cad_detail::resident_bytes();
    if (tess.estimate_memory && tess.max_resident_bytes > 0) {
      const double room = tess.max_resident_bytes > now ? double(tess.max_resident_bytes - now) : 0.0;
      // The estimate is as low as 0.47 of the mesher's count on large parts (DESIGN.md table):
      // refused where twice it passes the budget; below that the guard still stops the mesher.
      if (2 * need > room) {
        const Eigen::Vector3d& z = info.brep_size_mm;
        throw InputError(fmt::format(
            "{}: the part is {:.4g} x {:.4g} x {:.4g} mm: tessellating it at a deflection of {:g} mm would make "
            "about {:.3g} triangles and need {:.3g} to {:.3g} GB of memory, over the {:.3g} GB left (--max-memory, "
            "or 80 % of what is available): give a coarser --deflection (a scene's [part] deflection_mm), "
            "--units or --scale if the size is wrong, or a larger --max-memory",
            name, z.x() / mm_per_part_mm, z.y() / mm_per_part_mm, z.z() / mm_per_part_mm, deflection / mm_per_part_mm,
            n, need / 1e9, 2 * need / 1e9, room / 1e9));
      }
    }
  }
  IMeshTools_Parameters params;
  params.Deflection = deflection;
  params.Angle = tess.angle_deg * M_PI / 180.0;
  params.Relative = false;
  params.InParallel = tess.in_parallel;
  params.MeshAlgo = tess.delabella ? IMeshTools_MeshAlgoType_Delabella : IMeshTools_MeshAlgoType_Watson;
  const auto t0 = Clock::now();
  Handle(MemoryGuard) guard = new MemoryGuard(tess.max_resident_bytes);
  auto refuse_if_tripped = [&] {
    if (!guard->tripped()) return;
    int meshed = 0, faces = 0;
    for (const auto& s : shapes)
      for (TopExp_Explorer e(s, TopAbs_FACE); e.More(); e.Next(), ++faces) {
        TopLoc_Location l;
        meshed += !BRep_Tool::Triangulation(TopoDS::Face(e.Current()), l).IsNull();
      }
    throw InputError(fmt::format(
        "{}: tessellating at a deflection of {:g} mm was stopped at {:.2f} GB of memory (limit {:.2f} GB: "
        "--max-memory, or 80 % of what is available), {} of {} faces meshed: give a coarser --deflection "
        "(a scene's [part] deflection_mm), or check the part's unit",
        name, deflection / mm_per_part_mm, guard->seen() / 1e9, tess.max_resident_bytes / 1e9, meshed, faces));
  };
  for (const auto& s : shapes) {
    BRepMesh_IncrementalMesh mesher(s, params, guard->Start());
    refuse_if_tripped();
    if (params.MeshAlgo != IMeshTools_MeshAlgoType_Watson) {
      // A face Delabella could not triangulate is left without a triangulation; Watson's Delaunay
      // meshes those (the faces already meshed at this deflection are kept as they are).
      int missing = 0;
      for (TopExp_Explorer e(s, TopAbs_FACE); e.More(); e.Next()) {
        TopLoc_Location l;
        missing += BRep_Tool::Triangulation(TopoDS::Face(e.Current()), l).IsNull();
      }
      if (missing > 0) {
        IMeshTools_Parameters watson = params;
        watson.MeshAlgo = IMeshTools_MeshAlgoType_Watson;
        BRepMesh_IncrementalMesh again(s, watson, guard->Start());
        refuse_if_tripped();
        info.faces_remeshed += missing;
      }
    }
  }
  info.mesh_s = std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

// mm_per_given_unit: mm per unit of --units / [part] units where the user said the file's numbers
// are in that unit (tess.deflection_mm is then meant in it); 0: the file's own unit.
Mesh read_cad(const std::filesystem::path& path, const Tessellation& tess, double mm_per_given_unit,
              CadInfo* info_out) {
  const std::string name = path.string();
  const std::string ext = format_extension(path);
  const bool step = is_step_ext(ext);
  const bool brep = is_brep_ext(ext);
  if (!step && !brep && !is_iges_ext(ext)) throw InputError(fmt::format("{}: not a STEP, IGES or BREP file name", name));
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw InputError(fmt::format("{}: cannot open the CAD file", name));
  }
  if (!(tess.deflection_mm >= 0) || !std::isfinite(tess.deflection_mm))
    throw InputError(fmt::format("{}: deflection_mm must be a finite length >= 0 (got {})", name, tess.deflection_mm));
  if (!(tess.angle_deg > 0 && tess.angle_deg <= 90))
    throw InputError(fmt::format("{}: the angular limit must be in (0, 90] deg (got {})", name, tess.angle_deg));

  // OCCT prints its reader's progress and warnings on stdout by default: keep our outputs clean.
  static const bool quiet = [] {
    Message::DefaultMessenger()->RemovePrinters(STANDARD_TYPE(Message_Printer));
    return true;
  }();
  (void)quiet;
  // Shapes in mm whatever the file's unit (OCCT converts on transfer; set, not assumed).
  Interface_Static::SetCVal("xstep.cascade.unit", "MM");

  // Written through to the caller's as it is filled, so a refusal on the estimate still tells the size.
  CadInfo local;
  CadInfo& info = info_out ? *info_out : local;
  info = CadInfo();
  info.format = step ? "STEP" : brep ? "BREP" : "IGES";
  using Clock = std::chrono::steady_clock;
  auto since = [](Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  auto t0 = Clock::now();
  Handle(XCAFApp_Application) app = XCAFApp_Application::GetApplication();
  Handle(TDocStd_Document) doc;
  app->NewDocument("MDTV-XCAF", doc);
  struct CloseDoc {
    Handle(XCAFApp_Application) app;
    Handle(TDocStd_Document) doc;
    ~CloseDoc() {
      if (!doc.IsNull() && doc->IsOpened()) app->Close(doc);
    }
  } closer{app, doc};

  bool transferred = false;
  if (step) {
    STEPCAFControl_Reader reader;
    reader.SetNameMode(true);
    reader.SetColorMode(false);
    reader.SetLayerMode(false);
    IFSelect_ReturnStatus status;
    std::string content;
    if (is_gz(path)) {
      content = gunzip(path, name);
      std::istringstream in(content);
      status = reader.ChangeReader().ReadStream(name.c_str(), in);
    } else {
      status = reader.ReadFile(name.c_str());
    }
    if (status != IFSelect_RetDone) throw InputError(fmt::format("{}: cannot read the STEP file", name));
    info.read_s = since(t0);
    t0 = Clock::now();
    TColStd_SequenceOfAsciiString lengths, angles, solid_angles;
    reader.ChangeReader().FileUnits(lengths, angles, solid_angles);
    if (lengths.Length() > 0) {
      info.file_unit = lengths(1).ToCString();
      info.mm_per_file_unit = mm_per_occt_unit(info.file_unit);
    }
    if (reader.NbRootsForTransfer() == 0) throw InputError(fmt::format("{}: the STEP file has no shapes", name));
    transferred = reader.Transfer(doc);
  } else if (brep) {
    // One shape in OpenCASCADE's own text, without a unit (read as mm) or names (solid<j>/face<k>).
    TopoDS_Shape shape;
    const BRep_Builder builder;
    const std::string content = is_gz(path) ? gunzip(path, name) : std::string();
    std::ifstream file(path, std::ios::binary);
    std::istringstream unzipped(content);
    std::istream& in = is_gz(path) ? static_cast<std::istream&>(unzipped) : file;
    // The reader looks for its header line and prints to stdout where there is none: check first.
    std::string head(4096, '\0');
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
    head.resize(static_cast<std::size_t>(in.gcount()));
    if (head.find("CASCADE Topology V") == std::string::npos)
      throw InputError(fmt::format("{}: cannot read the BREP file (no \"CASCADE Topology\" header in its first 4 kB)", name));
    in.clear();
    in.seekg(0);
    try {
      BRepTools::Read(shape, in, builder);
    } catch (const Standard_Failure& e) {
      throw InputError(fmt::format("{}: cannot read the BREP file: {}", name, e.GetMessageString()));
    }
    if (shape.IsNull()) throw InputError(fmt::format("{}: cannot read the BREP file (no CASCADE Topology shape in it)", name));
    info.read_s = since(t0);
    t0 = Clock::now();
    // Without XCAF's automatic label name ("COMPOUND"): the file names nothing, so solid<j>/face<k>.
    const Standard_Boolean naming = XCAFDoc_ShapeTool::AutoNaming();
    XCAFDoc_ShapeTool::SetAutoNaming(Standard_False);
    XCAFDoc_DocumentTool::ShapeTool(doc->Main())->AddShape(shape, Standard_False);
    XCAFDoc_ShapeTool::SetAutoNaming(naming);
    transferred = true;
  } else {
    std::optional<TempFile> tmp;
    std::string file = name;
    if (is_gz(path)) {
      tmp.emplace(gunzip(path, name), ext);
      file = tmp->path.string();
    }
    IGESCAFControl_Reader reader;
    reader.SetNameMode(true);
    reader.SetColorMode(false);
    reader.SetLayerMode(false);
    if (reader.ReadFile(file.c_str()) != IFSelect_RetDone)
      throw InputError(fmt::format("{}: cannot read the IGES file", name));
    info.read_s = since(t0);
    t0 = Clock::now();
    if (auto model = Handle(IGESData_IGESModel)::DownCast(reader.Model()); !model.IsNull()) {
      const auto& g = model->GlobalSection();
      if (!g.UnitName().IsNull()) info.file_unit = g.UnitName()->ToCString();
      // IGES 5.3, global parameter 14 (units flag): 1 in, 2 mm, 3 named in parameter 15, 4 ft,
      // 5 mile, 6 m, 7 km, 8 mil, 9 micron, 10 cm, 11 microinch.
      static const double mm_per_flag[] = {0, 25.4, 1, 0, 304.8, 1609344, 1000, 1e6, 0.0254, 1e-3, 10, 2.54e-5};
      const int flag = g.UnitFlag();
      info.mm_per_file_unit = flag >= 1 && flag <= 11 ? mm_per_flag[flag] : 0;
      if (info.mm_per_file_unit == 0) info.mm_per_file_unit = mm_per_occt_unit(info.file_unit);
    }
    if (reader.NbRootsForTransfer() == 0) throw InputError(fmt::format("{}: the IGES file has no shapes", name));
    transferred = reader.Transfer(doc);
  }
  if (!transferred) throw InputError(fmt::format("{}: no shape could be transferred from the {} file", name, info.format));
  info.transfer_s = since(t0);

  const Handle(XCAFDoc_ShapeTool) st = XCAFDoc_DocumentTool::ShapeTool(doc->Main());
  TDF_LabelSequence roots;
  st->GetFreeShapes(roots);
  if (roots.Length() == 0) throw InputError(fmt::format("{}: the {} file has no shapes", name, info.format));

  Mesh mesh;
  mesh.name = name;
  MeshBuilder builder(mesh, info);
  // First the distinct shapes, tessellated once each in their own frame, then every instance.
  std::vector<TopoDS_Shape> shapes;
  for (int i = 1; i <= roots.Length(); ++i) visit(st, roots(i), TopLoc_Location(), "", builder, shapes, true);
  tessellate(shapes, tess, mm_per_given_unit, info, name);
  t0 = Clock::now();
  for (int i = 1; i <= roots.Length(); ++i) visit(st, roots(i), TopLoc_Location(), "", builder, shapes, false);
  info.convert_s = since(t0);

  if (info.solids == 0 && info.faces == 0) throw InputError(fmt::format("{}: the {} file has no faces", name, info.format));
  if (mesh.triangles.empty())
    throw InputError(fmt::format("{}: none of the {} faces of the {} file could be tessellated", name, info.faces, info.format));
  return mesh;
}


}  // namespace lts::sim

// The module's one entry point (sim/src/cad_import.cpp): 0 and the mesh, or 2 and the message of
// the InputError, 1 and another error's. No exception crosses the dlopen boundary. The name carries
// the version of its arguments (v5: mm_per_given_unit, the user's unit the deflection is meant in), so a program and a module of two
// different builds refuse each other cleanly instead of crashing.
extern "C" __attribute__((visibility("default"))) int lts_cad_read_v6(const char* path,
                                                                   const lts::sim::Tessellation* tess,
                                                                   double mm_per_given_unit,
                                                                   lts::sim::Mesh* mesh, lts::sim::CadInfo* info,
                                                                   std::string* error) {
  try {
    *mesh = lts::sim::read_cad(path, *tess, mm_per_given_unit, info);
    return 0;
  } catch (const lts::sim::InputError& e) {
    *error = e.what();
    return 2;
  } catch (const std::exception& e) {
    *error = std::string(path) + ": " + e.what();
    return 1;
  } catch (...) {
    *error = std::string(path) + ": OpenCASCADE failed on the file";
    return 1;
  }
}
