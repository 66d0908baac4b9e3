#include "lts/sim/mesh.hpp"

#include "mesh_readers.hpp"
#include "lts/sim/cad_import.hpp"

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <string_view>

#include <fmt/format.h>

namespace lts::sim {

Eigen::AlignedBox3d Mesh::bounds() const {
  Eigen::AlignedBox3d box;
  for (const auto& v : vertices_mm) box.extend(v);
  return box;
}

double Mesh::triangle_area_mm2(int t) const {
  const auto& tri = triangles[t];
  return 0.5 * (vertices_mm[tri[1]] - vertices_mm[tri[0]])
                   .cross(vertices_mm[tri[2]] - vertices_mm[tri[0]])
                   .norm();
}

Eigen::Vector3d Mesh::triangle_normal(int t) const {
  const auto& tri = triangles[t];
  return (vertices_mm[tri[1]] - vertices_mm[tri[0]])
      .cross(vertices_mm[tri[2]] - vertices_mm[tri[0]])
      .normalized();
}

int Mesh::group_index(const std::string& group) const {
  for (std::size_t i = 0; i < group_names.size(); ++i)
    if (group_names[i] == group) return static_cast<int>(i);
  return -1;
}

void validate_mesh(const Mesh& mesh) {
  if (mesh.triangles.empty()) throw InputError(fmt::format("{}: the mesh has no triangles", mesh.name));
  if (!mesh.two_sided.empty() && mesh.two_sided.size() != mesh.triangles.size())
    throw InputError(fmt::format("{}: two_sided has {} entries for {} triangles", mesh.name, mesh.two_sided.size(),
                                 mesh.triangles.size()));
  for (std::size_t i = 0; i < mesh.vertices_mm.size(); ++i)
    if (!mesh.vertices_mm[i].allFinite())
      throw InputError(fmt::format("{}: vertex {} is not finite", mesh.name, i + 1));
  const double scale = std::max(mesh.bounds().diagonal().norm(), 1e-300);
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k)
      if (mesh.triangles[t][k] < 0 || mesh.triangles[t][k] >= static_cast<int>(mesh.vertices_mm.size()))
        throw InputError(fmt::format("{}: triangle {} has a vertex index out of range", mesh.name, t + 1));
    // Degenerate: twice the area below (1e-12 of the part's size) squared, i.e. zero at double
    // rounding of the part's coordinates.
    if (!(2 * mesh.triangle_area_mm2(static_cast<int>(t)) > 1e-24 * scale * scale))
      throw InputError(fmt::format("{}: triangle {} is degenerate (zero area)", mesh.name, t + 1));
  }
}

namespace {

// assimp 5.2's PLY reader never returns on a header without its end_header line, and aborts on a
// vertex element without x, y and z (found by fuzz/fuzz_mesh; tests/sim/test_regressions.cpp).
// PLY files are read by mesh_readers.cpp; this check stays for PLY content under another extension.
void check_ply_content(const std::filesystem::path& path) {
  const std::string name = path.string();
  std::ifstream probe(path, std::ios::binary);
  if (!probe) throw InputError(fmt::format("{}: cannot open the mesh file", name));
  std::string head(1 << 20, '\0');
  probe.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(probe.gcount()));
  auto is_line = [&](std::size_t at, std::string_view word) {  // word, blanks, end of line
    if (head.compare(at, word.size(), word) != 0) return false;
    const std::size_t end = head.find_first_not_of(" \t\r", at + word.size());
    return end == std::string::npos || head[end] == '\n';
  };
  auto lower = [](char c) { return static_cast<char>(c | 0x20); };
  if (head.size() >= 3 && lower(head[0]) == 'p' && lower(head[1]) == 'l' && lower(head[2]) == 'y') {  // as assimp
    bool ended = false;
    for (std::size_t at = head.find('\n'); !ended && at != std::string::npos; at = head.find('\n', at + 1))
      ended = is_line(at + 1, "end_header");
    if (!ended) throw InputError(fmt::format("{}: cannot read the mesh: PLY header without an end_header line", name));
    throw InputError(fmt::format("{}: cannot read the mesh: PLY content under another extension (name it .ply)", name));
  }
}

// Anything else assimp reads (glTF, DirectX .X, OFF, 3DS, ...), in float (ai_real).
Mesh read_with_assimp(const std::filesystem::path& path) {
  const std::string name = path.string();
  check_ply_content(path);
  detail::check_declared_counts(path);
  Assimp::Importer importer;
  // Keep triangles as written: no normal generation, no smoothing; join identical vertices;
  // validate the data structure (turns the RAW importer's null child node and a cut binary file
  // into errors instead of crashes, issue 12). Polygons are fanned into triangles below, not by
  // aiProcess_Triangulate: assimp 5.2's triangulation asserts (abort) on malformed faces (found by
  // fuzz/fuzz_mesh). Degenerate and duplicate triangles are repaired by repair_mesh.
  const aiScene* scene = importer.ReadFile(name, aiProcess_JoinIdenticalVertices | aiProcess_ValidateDataStructure);
  if (!scene || !scene->mRootNode) {
    // An extension no reader claims: assimp then tries every reader on the content and reports the
    // last one's complaint (a VRML .wrl: "BLEND: BLENDER magic bytes are missing"), which names a
    // format the file is not. Say what the file's extension is and what lts reads instead.
    const std::string ext = path.extension().string();
    if (!ext.empty() && !importer.IsExtensionSupported(ext))
      throw InputError(fmt::format(
          "{}: cannot read the mesh: no reader for '{}' files (lts reads STEP, IGES, BREP, OBJ, STL, PLY, "
          "glTF and assimp 5.2's other formats: 3DS, DAE, FBX, OFF, X, ...); export the part as STEP, STL or PLY",
          name, ext));
    throw InputError(fmt::format("{}: cannot read the mesh: {}", name, importer.GetErrorString()));
  }

  Mesh mesh;
  mesh.name = name;
  mesh.repairs.float_input = true;
  std::map<std::string, int> group_ids;
  auto group_of = [&](const std::string& g) {
    auto [it, inserted] = group_ids.emplace(g, static_cast<int>(mesh.group_names.size()));
    if (inserted) mesh.group_names.push_back(g);
    return it->second;
  };
  std::function<void(const aiNode*, const aiMatrix4x4&, int)> visit = [&](const aiNode* node, const aiMatrix4x4& parent,
                                                                         int depth) {
    if (!node || depth > 1000)
      throw InputError(fmt::format("{}: cannot read the mesh: the file's node tree is broken (a null or too deep node)", name));
    const aiMatrix4x4 T = parent * node->mTransformation;
    for (unsigned m = 0; m < node->mNumMeshes; ++m) {
      if (node->mMeshes[m] >= scene->mNumMeshes || !scene->mMeshes[node->mMeshes[m]])
        throw InputError(fmt::format("{}: cannot read the mesh: a node names a mesh the file does not hold", name));
      const aiMesh* am = scene->mMeshes[node->mMeshes[m]];
      if (!(am->mPrimitiveTypes & (aiPrimitiveType_TRIANGLE | aiPrimitiveType_POLYGON))) continue;
      // Group: the mesh's own name, else the node's, else "default".
      std::string g = am->mName.length ? am->mName.C_Str() : node->mName.C_Str();
      if (g.empty() || g == "defaultobject" || g == "<OBJRoot>") g = "default";
      const int gid = group_of(g);
      const int base = static_cast<int>(mesh.vertices_mm.size());
      for (unsigned v = 0; v < am->mNumVertices; ++v) {
        const aiVector3D p = T * am->mVertices[v];
        mesh.vertices_mm.emplace_back(p.x, p.y, p.z);
      }
      for (unsigned f = 0; f < am->mNumFaces; ++f) {
        const aiFace& face = am->mFaces[f];
        // A polygon of n >= 3 vertices as a fan of n - 2 triangles (points and lines are skipped).
        for (unsigned k = 2; k < face.mNumIndices; ++k) {
          mesh.triangles.emplace_back(base + static_cast<int>(face.mIndices[0]),
                                      base + static_cast<int>(face.mIndices[k - 1]),
                                      base + static_cast<int>(face.mIndices[k]));
          mesh.group_of_triangle.push_back(gid);
        }
      }
    }
    for (unsigned c = 0; c < node->mNumChildren; ++c) visit(node->mChildren[c], T, depth + 1);
  };
  visit(scene->mRootNode, aiMatrix4x4(), 0);
  return mesh;
}

}  // namespace

Mesh load_mesh(const std::filesystem::path& path) {
  // A FIFO or a device would block the reader forever (or never end): meshes are regular files.
  if (std::error_code ec; std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    throw InputError(fmt::format("{}: not a regular file (a FIFO, device or folder); give a mesh file", path.string()));
  // STEP and IGES (also .gz): OpenCASCADE, at the default tessellation (sim/src/cad_import.cpp).
  if (is_cad_file(path)) return load_cad(path);
  std::optional<Mesh> read = detail::read_mesh_in_double(path);
  Mesh mesh = read ? std::move(*read) : read_with_assimp(path);
  if (mesh.triangles.empty())
    throw InputError(fmt::format("{}: the mesh has no triangles{}", mesh.name,
                                 mesh.vertices_mm.empty() ? " (nothing read: empty, or not a mesh file?)"
                                                          : fmt::format(" (a point cloud of {} points, not a mesh?)",
                                                                        mesh.vertices_mm.size())));
  repair_mesh(mesh);
  if (mesh.repairs.float_input) {
    // Half an ulp of a float at the largest coordinate: 2^-24 of it.
    double max_abs = 0;
    for (const auto& v : mesh.vertices_mm) max_abs = std::max(max_abs, v.cwiseAbs().maxCoeff());
    mesh.repairs.float_rounding_mm = std::ldexp(max_abs, -24);
  }
  validate_mesh(mesh);
  return mesh;
}

Mesh transformed(const Mesh& mesh, const Eigen::Isometry3d& T, double scale) {
  Mesh out = mesh;
  for (auto& v : out.vertices_mm) v = T * (scale * v);
  return out;
}

}  // namespace lts::sim
