// The output layer's closed sets (export formats, image and plot file types, shading modes,
// light kinds, built-in meshes) as tables, the names and messages derived from them, the options'
// validate() naming the field out of its domain, and the one markup-escaping routine.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <set>
#include <string>

#include "gonio/core/error.hpp"
#include "gonio/core/phong.hpp"
#include "gonio/output/export.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/markup.hpp"
#include "gonio/output/mesh.hpp"
#include "gonio/output/plot.hpp"
#include "gonio/output/render.hpp"
#include "gonio/output/report.hpp"

using namespace gonio;
using namespace gonio::output;

namespace {

// The InvalidOption `f` throws: its field, and its message must contain `text`.
std::string invalid_field(const std::function<void()>& f, const std::string& text = "") {
  try {
    f();
  } catch (const InvalidOption& e) {
    EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()), e.field() + " " + e.detail());
    return e.field();
  }
  ADD_FAILURE() << "no InvalidOption";
  return "";
}

}  // namespace

TEST(ExportFormats, TableHasOneRowPerFormatAndNamesRoundTrip) {
  ASSERT_EQ(export_formats().size(), kExportFormatCount);
  std::set<std::string> names;
  for (ExportFormat f : kAllExportFormats) {
    const ExportFormatInfo& info = export_format_info(f);
    EXPECT_EQ(info.format, f);
    EXPECT_EQ(parse_export_format(info.name), f);
    EXPECT_EQ(to_string(f), info.name);
    EXPECT_EQ(default_extension(f), info.extension);
    EXPECT_EQ(info.extension.front(), '.');
    EXPECT_FALSE(info.description.empty());
    EXPECT_FALSE(info.model.empty());
    EXPECT_NE(info.write, nullptr);
    names.insert(std::string(info.name));
  }
  EXPECT_EQ(names.size(), kExportFormatCount);
  EXPECT_EQ(export_format_names(), "mtl, mitsuba, mitsuba3, pbrt, gltf, brdf-explorer, merl");
  EXPECT_EQ(export_format_info(ExportFormat::Gltf).other_extensions, ".glb");
}

TEST(ExportFormats, UnknownNameListsTheTable) {
  EXPECT_EQ(invalid_field([] { parse_export_format("obj"); },
                          std::string("unknown export format 'obj' (known: ")
                              .append(export_format_names())
                              .append(")")),
            "format");
}

TEST(ExportOptions, ValidateNamesTheField) {
  ExportOptions o;
  EXPECT_NO_THROW(o.validate(ExportFormat::Mitsuba));
  o.material_name = "a<b";
  EXPECT_EQ(invalid_field([&] { o.validate(ExportFormat::Mtl); }, "'a<b'"), "material_name");
  o.material_name = "";
  EXPECT_EQ(invalid_field([&] { o.validate(ExportFormat::Mtl); }), "material_name");
  o.material_name = "ok";
  o.obj = "sphere.obj";
  EXPECT_NO_THROW(o.validate(ExportFormat::Mtl));
  EXPECT_EQ(invalid_field([&] { o.validate(ExportFormat::Gltf); }, "mtl"), "obj");
}

TEST(FileTypes, ImageAndPlotTypesFromTheExtensionInAnyCase) {
  EXPECT_EQ(image_file_type("a.png"), ImageFileType::Png);
  EXPECT_EQ(image_file_type("dir/a.EXR"), ImageFileType::Exr);
  EXPECT_EQ(invalid_field([] { image_file_type("a.bmp"); },
                          "a.bmp: unknown image type '.bmp' (use .png or .exr)"),
            "output");
  EXPECT_EQ(plot_file_type("p.SVG"), PlotFileType::Svg);
  EXPECT_EQ(plot_file_type("p.png"), PlotFileType::Png);
  EXPECT_EQ(invalid_field([] { plot_file_type("p.pdf"); }, "(use .svg or .png)"), "output");
  EXPECT_NO_THROW(check_report_path("r.HTM"));
  EXPECT_EQ(invalid_field([] { check_report_path("r.pdf"); }, "(use .html or .htm)"), "output");
  for (const ImageFileTypeInfo& t : image_file_types())
    EXPECT_EQ(image_file_type(std::string("x").append(t.extension)), t.type);
  for (const PlotFileTypeInfo& t : plot_file_types())
    EXPECT_EQ(plot_file_type(std::string("x").append(t.extension)), t.type);
}

TEST(Shadings, NamesRoundTripAndUnknownListsThem) {
  ASSERT_EQ(shadings().size(), 3u);
  for (const ShadingInfo& s : shadings()) {
    EXPECT_EQ(parse_shading(s.name), s.shading);
    EXPECT_EQ(to_string(s.shading), s.name);
  }
  EXPECT_EQ(invalid_field([] { parse_shading("smooth"); },
                          "unknown shading 'smooth' (known: flat, gouraud or phong)"),
            "shading");
}

TEST(LightKinds, EveryKindParsesItsOwnSyntaxAndCountsAreChecked) {
  ASSERT_EQ(light_kinds().size(), 3u);
  EXPECT_TRUE(std::holds_alternative<PointLight>(parse_light("point:1,2,3")));
  EXPECT_TRUE(std::holds_alternative<DirectionalLight>(parse_light("dir:1,2,3,0.5")));
  EXPECT_TRUE(std::holds_alternative<AreaLight>(parse_light("area:0,4,0,2")));
  EXPECT_EQ(
      invalid_field([] { parse_light("spot:1,2,3"); }, "unknown kind 'spot' (point, dir or area)"),
      "lights");
  EXPECT_EQ(invalid_field([] { parse_light("1,2,3"); }, "expected point:X,Y,Z[,I], dir:"),
            "lights");
  EXPECT_EQ(invalid_field([] { parse_light("area:0,4,0"); }, "area:X,Y,Z,SIZE[,N[,I]]"), "lights");
  EXPECT_EQ(invalid_field([] { parse_light("point:1,1,1,-5"); }, "intensity must be >= 0"),
            "lights");
}

TEST(BuiltinMeshes, NamesFindTheirMeshAndPathsAreNotNames) {
  for (const BuiltinMesh& m : builtin_meshes()) {
    EXPECT_EQ(find_builtin_mesh(m.name), &m);
    EXPECT_GT(make_mesh(std::string(m.name)).triangles.size(), 0u);
  }
  EXPECT_EQ(find_builtin_mesh("sphere.obj"), nullptr);
  EXPECT_EQ(find_builtin_mesh("box")->view_yaw_deg, 35);
  EXPECT_EQ(find_builtin_mesh("sphere")->view_pitch_deg, 0);
}

TEST(RenderOptions, ValidateNamesTheFirstFieldOutOfItsDomain) {
  EXPECT_NO_THROW(RenderOptions{}.validate());
  auto field_of = [](const std::function<void(RenderOptions&)>& change) {
    RenderOptions o;
    change(o);
    return invalid_field([&] { o.validate(); });
  };
  EXPECT_EQ(field_of([](RenderOptions& o) { o.width = 0; }), "width");
  EXPECT_EQ(field_of([](RenderOptions& o) { o.height = kMaxRenderSize + 1; }), "height");
  EXPECT_EQ(field_of([](RenderOptions& o) { o.ambient = -1; }), "ambient");
  EXPECT_EQ(field_of([](RenderOptions& o) { o.ambient = std::nan(""); }), "ambient");
  EXPECT_EQ(field_of([](RenderOptions& o) { o.yaw_deg = INFINITY; }), "yaw_deg");
  EXPECT_EQ(field_of([](RenderOptions& o) { o.pitch_deg = std::nan(""); }), "pitch_deg");
  EXPECT_EQ(field_of([](RenderOptions& o) { o.fov_deg = 170; }), "fov_deg");
  EXPECT_EQ(field_of([](RenderOptions& o) { o.fill = 0; }), "fill");
  EXPECT_EQ(field_of([](RenderOptions& o) { o.floor_albedo = 1.5; }), "floor_albedo");
  EXPECT_EQ(field_of([](RenderOptions& o) { o.threads = -1; }), "threads");
  EXPECT_EQ(field_of([](RenderOptions& o) {
              PointLight p;
              p.intensity = -2;
              o.lights = {p};
            }),
            "lights");
  // render_image checks its options before any work.
  RenderOptions bad;
  bad.width = 0;
  PhongModel m(PhongVariant::Classic, 3, true);
  const PhongBrdf brdf(m, rgb_channels());
  EXPECT_THROW(render_image(make_box(), brdf, bad), InvalidOption);
  EXPECT_EQ(invalid_field([] { render_side_by_side(make_box(), {}, {}); }), "brdfs");
}

TEST(PngOptions, ExposureMustBeFiniteAndPositive) {
  PngOptions o;
  EXPECT_NO_THROW(o.validate());
  o.exposure = 0;
  EXPECT_EQ(invalid_field([&] { o.validate(); }, "> 0"), "exposure");
  o.exposure = NAN;
  EXPECT_EQ(invalid_field([&] { encode_png(Image(2, 2), o); }), "exposure");
}

TEST(PlotOptions, ValidateNamesTheField) {
  PlotOptions o;
  EXPECT_NO_THROW(o.validate());
  o.incidence_deg = {0, 10, 20, 30, 40, 50, 60};
  EXPECT_EQ(invalid_field([&] { o.validate(); }, "at most 6 slices"), "incidence_deg");
  o.incidence_deg = {100};
  EXPECT_EQ(invalid_field([&] { o.validate(); }, "[0, 90) degrees, got 100"), "incidence_deg");
  o.incidence_deg = {};
  o.decades = 0;
  EXPECT_EQ(invalid_field([&] { o.validate(); }), "decades");
  o.decades = 3;
  o.max_points_per_slice = 0;
  EXPECT_EQ(invalid_field([&] { o.validate(); }), "max_points_per_slice");
  o.max_points_per_slice = 10;
  o.plane_tolerance_deg = -1;
  EXPECT_EQ(invalid_field([&] { o.validate(); }), "plane_tolerance_deg");
}

TEST(ReportOptions, PreviewSizeIsChecked) {
  ReportOptions o;
  EXPECT_NO_THROW(o.validate());
  o.preview_size = 0;
  EXPECT_EQ(invalid_field([&] { o.validate(); }), "preview_size");
  EXPECT_EQ(invalid_field([&] { report_html(ReportInputs{}, o); }), "preview_size");
}

TEST(Markup, EscapesTextAndAttributesAndComments) {
  EXPECT_EQ(markup_escape("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c'");
  EXPECT_EQ(markup_escape("plain"), "plain");
  EXPECT_EQ(markup_comment_text("a--b---c"), "a- -b- - -c");
  EXPECT_EQ(markup_comment_text("a-b"), "a-b");
}
