// The glTF 2.0 export: a UV sphere with a metallic-roughness material (fit model "gltf": the
// specification's Appendix B with KHR_materials_specular and KHR_materials_ior) fitted to the
// source, as .gltf JSON with an embedded buffer or as a binary .glb container.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <nlohmann/json.hpp>
#include <vector>

#include "common.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/mesh.hpp"

namespace gonio::output::exporters {

// glTF 2.0: a UV sphere (POSITION, NORMAL, TEXCOORD_0, uint16 indices) with the material.
void write_gltf(const ExportSource& src, const std::filesystem::path& out,
                const ExportOptions& opts, ExportReport& rep) {
  const Target t = fit_target(src, "gltf", opts, rep.notes);
  const Mesh mesh = make_uv_sphere(32, 64);
  const std::size_t nv = mesh.vertex_count();
  std::vector<std::uint8_t> buf;
  auto put_f32 = [&](float f) {
    std::uint8_t b[4];
    std::memcpy(b, &f, 4);
    buf.insert(buf.end(), b, b + 4);
  };
  Vec3 lo = Vec3::Constant(HUGE_VAL), hi = Vec3::Constant(-HUGE_VAL);
  for (const Vec3& p : mesh.positions) {
    for (int k = 0; k < 3; ++k) {
      const float f = static_cast<float>(p[k]);
      put_f32(f);
      lo[k] = std::min(lo[k], static_cast<double>(f));
      hi[k] = std::max(hi[k], static_cast<double>(f));
    }
  }
  const std::size_t normals_offset = buf.size();
  for (const Vec3& n : mesh.normals) {
    const Vec3 u = n.normalized();
    for (int k = 0; k < 3; ++k) put_f32(static_cast<float>(u[k]));
  }
  const std::size_t uv_offset = buf.size();
  for (const auto& uv : mesh.uvs) {
    put_f32(static_cast<float>(uv[0]));
    put_f32(static_cast<float>(1.0 - uv[1]));  // glTF's v runs downwards
  }
  const std::size_t index_offset = buf.size();
  for (const auto& tri : mesh.triangles)
    for (int i : tri) {
      const auto v = static_cast<std::uint16_t>(i);
      buf.push_back(static_cast<std::uint8_t>(v & 0xff));
      buf.push_back(static_cast<std::uint8_t>(v >> 8));
    }
  const std::size_t index_bytes = buf.size() - index_offset;
  while (buf.size() % 4) buf.push_back(0);

  using nlohmann::json;
  const auto base = t.rgb("base_color");
  json conv = t.conversion.to_json();
  json extras = {{"gonio_conversion", conv}};
  if (t.conversion.fidelity >= 0) extras["fidelity"] = t.conversion.fidelity_json();
  if (src.material) extras["gonio_source"] = to_json(*src.material);
  json material = {
      {"name", opts.material_name},
      {"pbrMetallicRoughness",
       {{"baseColorFactor", {base[0], base[1], base[2], 1.0}},
        {"metallicFactor", t.value("metallic")},
        {"roughnessFactor", t.value("roughness")}}},
      {"extensions",
       {{"KHR_materials_ior", {{"ior", t.value("ior")}}},
        {"KHR_materials_specular",
         {{"specularFactor", t.value("specular")}, {"specularColorFactor", {1.0, 1.0, 1.0}}}}}},
      {"extras", extras}};
  const bool glb = out.extension() == ".glb";
  json buffer = {{"byteLength", buf.size()}};
  if (!glb) buffer["uri"] = data_uri("application/octet-stream", buf);
  json gltf = {
      {"asset",
       {{"version", "2.0"},
        {"generator", std::string("gonio ") + GONIO_VERSION},
        {"extras", {{"gonio_conversion", conv}}}}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"mesh", 0}, {"name", "gonio_sphere"}}}},
      {"meshes",
       {{{"name", "sphere"},
         {"primitives",
          {{{"attributes", {{"POSITION", 0}, {"NORMAL", 1}, {"TEXCOORD_0", 2}}},
            {"indices", 3},
            {"material", 0},
            {"mode", 4}}}}}}},
      {"materials", {material}},
      {"buffers", {buffer}},
      {"bufferViews",
       {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", nv * 12}, {"target", 34962}},
        {{"buffer", 0}, {"byteOffset", normals_offset}, {"byteLength", nv * 12}, {"target", 34962}},
        {{"buffer", 0}, {"byteOffset", uv_offset}, {"byteLength", nv * 8}, {"target", 34962}},
        {{"buffer", 0},
         {"byteOffset", index_offset},
         {"byteLength", index_bytes},
         {"target", 34963}}}},
      {"accessors",
       {{{"bufferView", 0},
         {"componentType", 5126},
         {"count", nv},
         {"type", "VEC3"},
         {"min", {lo.x(), lo.y(), lo.z()}},
         {"max", {hi.x(), hi.y(), hi.z()}}},
        {{"bufferView", 1}, {"componentType", 5126}, {"count", nv}, {"type", "VEC3"}},
        {{"bufferView", 2}, {"componentType", 5126}, {"count", nv}, {"type", "VEC2"}},
        {{"bufferView", 3},
         {"componentType", 5123},
         {"count", mesh.triangles.size() * 3},
         {"type", "SCALAR"}}}}};
  gltf["extensionsUsed"] = {"KHR_materials_ior", "KHR_materials_specular"};
  if (!rep.notes.empty()) gltf["asset"]["extras"]["gonio_notes"] = rep.notes;
  if (!glb) {
    write_file(out, gltf.dump(2) + "\n");
  } else {
    std::string js = gltf.dump();
    while (js.size() % 4) js += ' ';
    std::vector<std::uint8_t> bin;
    auto put_u32 = [&](std::uint32_t v) {
      for (int k = 0; k < 4; ++k) bin.push_back(static_cast<std::uint8_t>(v >> (8 * k)));
    };
    const std::size_t total = 12 + 8 + js.size() + 8 + buf.size();
    put_u32(0x46546C67u);  // "glTF"
    put_u32(2);
    put_u32(static_cast<std::uint32_t>(total));
    put_u32(static_cast<std::uint32_t>(js.size()));
    put_u32(0x4E4F534Au);  // "JSON"
    bin.insert(bin.end(), js.begin(), js.end());
    put_u32(static_cast<std::uint32_t>(buf.size()));
    put_u32(0x004E4942u);  // "BIN\0"
    bin.insert(bin.end(), buf.begin(), buf.end());
    write_file(out, bin);
  }
  rep.files.push_back(out);
  rep.conversion = t.conversion;
}

}  // namespace gonio::output::exporters
