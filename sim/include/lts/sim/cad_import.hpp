#pragma once
// CAD import (STEP AP203/AP214/AP242, IGES; also gzipped) through OpenCASCADE, and the units and
// orientation of a part file (DESIGN.md "CAD import and units"). OpenCASCADE stays PRIVATE to
// lts_sim: nothing of it appears here.

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "lts/sim/mesh.hpp"

namespace lts::sim {

// How a B-rep is tessellated: BRepMesh_IncrementalMesh with an absolute chordal deflection (the
// largest distance between a triangle and the surface it stands for) and an angular limit (the
// largest angle between the normals at a triangle's two ends of an edge).
struct Tessellation {
  double deflection_mm = 0;   // 0: 1e-3 x the part's bounding-box diagonal
  double angle_deg = 20;
  // OpenCASCADE's own parallel mode (IMeshTools_Parameters::InParallel: edges, then faces, in TBB
  // tasks) or one thread; the same triangles either way (bench/bench_cad.cpp compares the times).
  bool in_parallel = true;
  // The 2D Delaunay of each face: Delabella's (IMeshTools_MeshAlgoType_Delabella; a face it cannot
  // triangulate gets Watson's) or Watson's only (OCCT's default). Delabella is about 3x faster on
  // 100 k triangles with the same closed shells and volumes (DESIGN.md "CAD import and units").
  bool delabella = true;
  // The mesher stops, and load_cad throws InputError naming the deflection, once the process'
  // resident memory passes this many bytes (polled through OpenCASCADE's progress indicator
  // between the mesher's steps): a too fine deflection on a large part is refused before the
  // kernel runs out of memory. 0: no limit. load_part sets it from PartUnits::max_memory_bytes.
  std::size_t max_resident_bytes = 0;
  // Before meshing, the triangles and memory the deflection would take are estimated from the
  // B-rep (faces' areas and boxes; DESIGN.md "CAD import and units"): load_cad throws InputError at
  // once, naming the part's size and the estimate, where twice it passes max_resident_bytes.
  // false: only the guard above (tests of the guard).
  bool estimate_memory = true;
};

// True for .step .stp .iges .igs (any case), also with a trailing .gz.
bool is_cad_file(const std::filesystem::path& path);

// What the CAD file itself says, for messages: "STEP" or "IGES" and the file's length unit as
// written in it ("millimetre", "inch", ...). The shapes are always converted to mm.
struct CadInfo {
  std::string format;
  std::string file_unit;
  double mm_per_file_unit = 1;
  int solids = 0, faces = 0;
  // Wall seconds per stage of load_cad, for bench/bench_cad.cpp: reading the file (with gunzip),
  // the XCAF transfer to B-rep, BRepMesh_IncrementalMesh, and building the Mesh from the faces'
  // triangulations (with the assembly walk).
  double read_s = 0, transfer_s = 0, mesh_s = 0, convert_s = 0;
  // Faces Delabella's Delaunay left untriangulated, meshed again with Watson's.
  int faces_remeshed = 0;
  // The B-rep's bounding box (BRepBndLib, in OpenCASCADE's mm) and the triangles estimated before
  // meshing (Tessellation::estimate_memory), with the seconds the estimate took. Filled also when
  // load_part is refused on the estimate.
  Eigen::Vector3d brep_size_mm = Eigen::Vector3d::Zero();
  double estimated_triangles = 0, estimate_s = 0;
};

// Reads a STEP or IGES file in double precision, converts it to mm by the file's own length unit
// and tessellates it. One mesh group per B-rep face, named "<product>/face<k>" (XCAF product or
// solid names where the file has them; "solid<j>" otherwise; "<product>/solid<j>/face<k>" for a
// product of several solids; faces in no solid: "<product>/sheet/face<k>"). Triangles run
// counter-clockwise seen from outside (the face's orientation, TopAbs_REVERSED flips). Throws
// InputError naming the file: unreadable, no shapes, nothing that tessellates.
Mesh load_cad(const std::filesystem::path& path, const Tessellation& tess = {}, CadInfo* info = nullptr);

// The part file's frame: its length unit and its up axis, said by the user or taken from the
// format (glTF: metres, Y-up; STEP/IGES: the file's own unit, Z-up; everything else mm, Z-up).
struct PartUnits {
  std::string units;   // "" (the format's default) | mm | cm | m | in
  std::string up;      // "" (the format's default) | z | y
  double deflection_mm = 0;  // CAD files only; 0: Tessellation's default
  // CAD files only: the memory the tessellation may add to what the process holds (--max-memory);
  // 0: 80 % of what is available (sim/memory.hpp available_memory_bytes), no limit if unknown.
  std::size_t max_memory_bytes = 0;
};

// mm per unit for "mm", "cm", "m", "in"; throws InputError naming `what` otherwise.
double mm_per_unit(const std::string& unit, const std::string& what);

// The format's default unit ("mm", "m") and up axis ("z", "y") for a file, by its extension.
std::string default_units(const std::filesystem::path& path);
std::string default_up(const std::filesystem::path& path);

// What load_part did, for the one-line report every run prints.
struct PartReport {
  std::string units, up;        // as applied ("file" for a CAD file's own unit)
  std::string units_source;     // "given" or "format default" or the CAD file's unit name
  Eigen::Vector3d size_mm = Eigen::Vector3d::Zero();  // bounding box of the mesh in mm
  std::string warning;          // non-empty when the size suggests another unit
  std::optional<CadInfo> cad;
};

// Loads a part or fixture file (load_mesh, or load_cad for CAD files) and brings it to mm, Z-up:
// x_mm = mm_per_unit * A_up * x_file with A_up = identity for Z-up and the rotation +90 deg about X
// (y -> z, z -> -y) for Y-up. The result's frame is the part frame of DESIGN.md.
Mesh load_part(const std::filesystem::path& path, const PartUnits& units = {}, PartReport* report = nullptr);

// "size 120.0 x 40.0 x 12.5 mm" line for a mesh in mm, and a warning naming the likely unit when
// the largest side is below 1 mm or above 5 m (empty otherwise).
std::string size_warning(const Eigen::Vector3d& size_mm, const std::string& units_applied);

// One line per group: name, triangles, area (mm^2), bounding box (mm), for --list-groups.
std::string list_groups(const Mesh& mesh);

}  // namespace lts::sim
