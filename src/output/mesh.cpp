// Mesh generators (UV sphere, box with per-face normals), the table of built-in meshes, and the
// Wavefront OBJ reader/writer.
#include "gonio/output/mesh.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <tuple>

#include "gonio/core/error.hpp"
#include "gonio/output/image.hpp"

namespace gonio::output {

void Mesh::validate(const std::string& source) const {
  if (positions.empty() || triangles.empty()) throw Error(source + ": mesh has no triangles");
  if (normals.size() != positions.size())
    throw Error(source + ": mesh needs one normal per vertex");
  if (!uvs.empty() && uvs.size() != positions.size())
    throw Error(source + ": mesh needs one uv per vertex or none");
  const int n = static_cast<int>(positions.size());
  for (const auto& t : triangles)
    for (int i : t)
      if (i < 0 || i >= n) throw Error(source + ": triangle index out of range");
  for (std::size_t i = 0; i < positions.size(); ++i)
    if (!positions[i].allFinite() || !normals[i].allFinite())
      throw Error(source + ": vertex " + std::to_string(i) + " is not finite");
}

Mesh make_uv_sphere(int rings, int segments) {
  if (rings < 2 || segments < 3 || rings > 2048 || segments > 4096)
    throw Error("sphere tessellation out of range");
  Mesh m;
  for (int r = 0; r <= rings; ++r) {
    const double v = static_cast<double>(r) / rings;
    const double theta = v * kPi;  // from +y (top) down
    for (int s = 0; s <= segments; ++s) {
      const double u = static_cast<double>(s) / segments;
      const double phi = u * 2.0 * kPi;
      const Vec3 p(std::sin(theta) * std::sin(phi), std::cos(theta),
                   std::sin(theta) * std::cos(phi));
      m.positions.push_back(p);
      m.normals.push_back(p);
      m.uvs.push_back({u, 1.0 - v});
    }
  }
  const int stride = segments + 1;
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      const int a = r * stride + s, b = a + stride, c = b + 1, d = a + 1;
      if (r != 0) m.triangles.push_back({a, b, d});
      if (r != rings - 1) m.triangles.push_back({d, b, c});
    }
  return m;
}

Mesh make_box(double h) {
  Mesh m;
  // Each face: normal, and two in-plane axes (u, v) with u x v = normal.
  const Vec3 axes[6][3] = {
      {Vec3::UnitX(), Vec3::UnitY(), Vec3::UnitZ()}, {-Vec3::UnitX(), Vec3::UnitZ(), Vec3::UnitY()},
      {Vec3::UnitY(), Vec3::UnitZ(), Vec3::UnitX()}, {-Vec3::UnitY(), Vec3::UnitX(), Vec3::UnitZ()},
      {Vec3::UnitZ(), Vec3::UnitX(), Vec3::UnitY()}, {-Vec3::UnitZ(), Vec3::UnitY(), Vec3::UnitX()},
  };
  for (const auto& f : axes) {
    const Vec3& n = f[0];
    const Vec3& u = f[1];
    const Vec3& v = f[2];
    const int base = static_cast<int>(m.positions.size());
    const double cu[4] = {-1, 1, 1, -1}, cv[4] = {-1, -1, 1, 1};
    for (int k = 0; k < 4; ++k) {
      m.positions.push_back(h * (n + cu[k] * u + cv[k] * v));
      m.normals.push_back(n);
      m.uvs.push_back({0.5 * (cu[k] + 1), 0.5 * (cv[k] + 1)});
    }
    // u x v == n keeps the winding counter-clockwise seen from outside.
    m.triangles.push_back({base, base + 1, base + 2});
    m.triangles.push_back({base, base + 2, base + 3});
  }
  return m;
}

namespace {

// The meshes make_mesh knows by name. How to add one: a row here with its generator; the
// command line's --mesh help follows from the row.
constexpr BuiltinMesh kBuiltinMeshes[] = {
    {"sphere", "a UV sphere with smooth normals", [] { return make_uv_sphere(); }, 0, 0},
    {"box", "a cube with per-face normals", [] { return make_box(); }, 35, 25},
};

}  // namespace

std::span<const BuiltinMesh> builtin_meshes() {
  return kBuiltinMeshes;
}

const BuiltinMesh* find_builtin_mesh(std::string_view name) {
  for (const BuiltinMesh& m : kBuiltinMeshes)
    if (m.name == name) return &m;
  return nullptr;
}

Mesh make_mesh(const std::string& name_or_path) {
  if (const BuiltinMesh* m = find_builtin_mesh(name_or_path)) return m->make();
  return read_obj(name_or_path);
}

namespace {

double parse_number(std::string_view tok, const std::string& where) {
  double v = 0;
  const auto res = std::from_chars(tok.data(), tok.data() + tok.size(), v);
  if (res.ec != std::errc() || res.ptr != tok.data() + tok.size() || !std::isfinite(v))
    throw Error(where + ": '" + std::string(tok) + "' is not a finite number");
  return v;
}

int resolve_index(std::string_view tok, std::size_t count, const std::string& where) {
  long v = 0;
  const auto res = std::from_chars(tok.data(), tok.data() + tok.size(), v);
  if (res.ec != std::errc() || res.ptr != tok.data() + tok.size() || v == 0)
    throw Error(where + ": bad index '" + std::string(tok) + "'");
  const long n = static_cast<long>(count);
  const long i = v > 0 ? v - 1 : n + v;
  if (i < 0 || i >= n) throw Error(where + ": index " + std::string(tok) + " is out of range");
  return static_cast<int>(i);
}

}  // namespace

Mesh read_obj(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw Error(path.string() + ": cannot open OBJ file");
  std::vector<Vec3> pos, nrm;
  std::vector<std::array<double, 2>> tex;
  Mesh m;
  std::map<std::tuple<int, int, int>, int> vertex_of;  // (v, vt, vn) -> mesh vertex
  std::vector<bool> needs_normal;
  std::string line;
  int line_no = 0;
  constexpr std::size_t kMaxItems = 50'000'000;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string where = path.string() + ":" + std::to_string(line_no);
    std::istringstream ls(line);
    std::string key;
    if (!(ls >> key) || key[0] == '#') continue;
    std::vector<std::string> toks;
    for (std::string t; ls >> t;) toks.push_back(t);
    if (key == "v" || key == "vn") {
      if (toks.size() < 3) throw Error(where + ": '" + key + "' needs three numbers");
      Vec3 p(parse_number(toks[0], where), parse_number(toks[1], where),
             parse_number(toks[2], where));
      (key == "v" ? pos : nrm).push_back(p);
    } else if (key == "vt") {
      if (toks.empty()) throw Error(where + ": 'vt' needs a number");
      tex.push_back(
          {parse_number(toks[0], where), toks.size() > 1 ? parse_number(toks[1], where) : 0.0});
    } else if (key == "f") {
      if (toks.size() < 3) throw Error(where + ": a face needs at least three vertices");
      std::vector<int> face;
      for (const std::string& t : toks) {
        std::string_view sv(t);
        const auto s1 = sv.find('/');
        const std::string_view vs = sv.substr(0, s1);
        std::string_view ts, ns;
        if (s1 != std::string_view::npos) {
          const auto rest = sv.substr(s1 + 1);
          const auto s2 = rest.find('/');
          ts = rest.substr(0, s2);
          if (s2 != std::string_view::npos) ns = rest.substr(s2 + 1);
        }
        const int vi = resolve_index(vs, pos.size(), where);
        const int ti = ts.empty() ? -1 : resolve_index(ts, tex.size(), where);
        const int ni = ns.empty() ? -1 : resolve_index(ns, nrm.size(), where);
        const auto key3 = std::make_tuple(vi, ti, ni);
        auto it = vertex_of.find(key3);
        if (it == vertex_of.end()) {
          const int id = static_cast<int>(m.positions.size());
          m.positions.push_back(pos[static_cast<std::size_t>(vi)]);
          m.normals.push_back(ni >= 0 ? nrm[static_cast<std::size_t>(ni)].normalized()
                                      : Vec3::Zero());
          needs_normal.push_back(ni < 0);
          it = vertex_of.emplace(key3, id).first;
        }
        face.push_back(it->second);
      }
      for (std::size_t k = 1; k + 1 < face.size(); ++k)
        m.triangles.push_back({face[0], face[k], face[k + 1]});
    }
    if (pos.size() + nrm.size() + m.triangles.size() > kMaxItems)
      throw Error(where + ": OBJ file is too large (over 50 million items)");
  }
  if (m.triangles.empty()) throw Error(path.string() + ": OBJ file has no faces");
  // Smooth normals where the file gave none: area-weighted face normals at shared positions.
  bool any_missing = false;
  for (bool b : needs_normal) any_missing = any_missing || b;
  if (any_missing) {
    std::map<std::tuple<double, double, double>, Vec3> acc;
    auto key_of = [](const Vec3& p) { return std::make_tuple(p.x(), p.y(), p.z()); };
    for (const auto& t : m.triangles) {
      const Vec3 fn = (m.positions[static_cast<std::size_t>(t[1])] -
                       m.positions[static_cast<std::size_t>(t[0])])
                          .cross(m.positions[static_cast<std::size_t>(t[2])] -
                                 m.positions[static_cast<std::size_t>(t[0])]);
      for (int i : t) {
        acc.try_emplace(key_of(m.positions[static_cast<std::size_t>(i)]), Vec3::Zero())
            .first->second += fn;
      }
    }
    for (std::size_t i = 0; i < m.positions.size(); ++i)
      if (needs_normal[i]) {
        const Vec3 n = acc[key_of(m.positions[i])];
        m.normals[i] = n.norm() > 0 ? n.normalized() : Vec3::UnitZ();
      }
  }
  m.validate(path.string());
  return m;
}

std::string format_obj(const Mesh& mesh, const ObjWriteOptions& opts) {
  std::ostringstream os;
  os.precision(9);
  if (!opts.comment.empty()) {
    std::istringstream cs(opts.comment);
    for (std::string l; std::getline(cs, l);) os << "# " << l << "\n";
  }
  if (!opts.mtllib.empty()) os << "mtllib " << opts.mtllib << "\n";
  os << "o gonio_mesh\n";
  for (const Vec3& p : mesh.positions) os << "v " << p.x() << ' ' << p.y() << ' ' << p.z() << "\n";
  for (const auto& t : mesh.uvs) os << "vt " << t[0] << ' ' << t[1] << "\n";
  for (const Vec3& n : mesh.normals) os << "vn " << n.x() << ' ' << n.y() << ' ' << n.z() << "\n";
  if (!opts.material.empty()) os << "usemtl " << opts.material << "\n";
  const bool uv = !mesh.uvs.empty();
  for (const auto& t : mesh.triangles) {
    os << "f";
    for (int i : t) {
      const int k = i + 1;
      os << ' ' << k << '/';
      if (uv) os << k;
      os << '/' << k;
    }
    os << "\n";
  }
  return os.str();
}

void write_obj(const std::filesystem::path& path, const Mesh& mesh, const ObjWriteOptions& opts) {
  write_file(path, format_obj(mesh, opts));
}

}  // namespace gonio::output
