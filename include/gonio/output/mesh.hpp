// Triangle meshes for previews and exports: a UV sphere (smooth per-vertex normals), a box
// (per-face normals: each corner repeated once per face with that face's normal), and Wavefront
// OBJ reading and writing. The built-in meshes are one table (builtin_meshes()).
#pragma once

#include <array>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/core/geometry.hpp"

namespace gonio::output {

struct Mesh {
  std::vector<Vec3> positions;
  std::vector<Vec3> normals;                  // one unit normal per vertex
  std::vector<std::array<double, 2>> uvs;     // empty or one per vertex
  std::vector<std::array<int, 3>> triangles;  // counter-clockwise seen from outside

  std::size_t vertex_count() const { return positions.size(); }
  // Throws Error when sizes disagree, an index is out of range or a value is not finite.
  void validate(const std::string& source = "mesh") const;
};

// Unit sphere at the origin with `rings` latitude bands and `segments` longitude bands.
Mesh make_uv_sphere(int rings = 48, int segments = 96);
// Axis-aligned box [-h, h]^3 with 24 vertices (4 per face) carrying the face normals.
Mesh make_box(double half_size = 0.7);
// A mesh make_mesh knows by name.
struct BuiltinMesh {
  std::string_view name;         // "sphere", "box"
  std::string_view description;  // one line
  Mesh (*make)();
  // The object orientation it is best seen from when none is given (RenderOptions yaw_deg and
  // pitch_deg): a box is turned to show three faces.
  double view_yaw_deg, view_pitch_deg;
};
std::span<const BuiltinMesh> builtin_meshes();
// The built-in mesh of that name, or nullptr.
const BuiltinMesh* find_builtin_mesh(std::string_view name);

// A built-in mesh by name ("sphere", "box") or else the OBJ file of that path.
Mesh make_mesh(const std::string& name_or_path);

// Reads v / vn / vt / f (polygons fan-triangulated, negative indices allowed). Vertices are
// split per distinct (position, normal) pair; faces without normals get area-weighted smooth
// normals. Errors name the file and line.
Mesh read_obj(const std::filesystem::path& path);

struct ObjWriteOptions {
  std::string mtllib;    // written as "mtllib <name>" when not empty
  std::string material;  // written as "usemtl <name>" when not empty
  std::string comment;   // optional "# ..." lines at the top
};
std::string format_obj(const Mesh& mesh, const ObjWriteOptions& opts = {});
void write_obj(const std::filesystem::path& path, const Mesh& mesh,
               const ObjWriteOptions& opts = {});

}  // namespace gonio::output
