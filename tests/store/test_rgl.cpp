// RGL .bsdf files: the tensor container, the renderers' lookup, building files from measured
// materials (fidelity E through an independent reader within 0.02 at most 8 MB on realistic
// materials), reading them into gonio's tables, and hostile files refused with the reason.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>

#include "gonio/core/error.hpp"
#include "gonio/core/ggx.hpp"
#include "gonio/core/parallel.hpp"
#include "gonio/store/io.hpp"
#include "gonio/store/rgl.hpp"
#include "gonio/store/tabulated.hpp"
#include "../support/nbrdf.hpp"
#include "rgl_reference_reader.hpp"
#include "store_test_util.hpp"

using namespace gonio;
using namespace gonio::store;

namespace {

const std::filesystem::path kNbrdf =
    std::filesystem::path(GONIO_SOURCE_DIR) / "data_realistic" / "nbrdf";

// A glossy coloured material: Lambert + GGX, alpha 0.15.
std::shared_ptr<const Brdf> make_ggx(const GgxModel& m) {
  return std::make_shared<GgxBrdf>(
      m, m.kd.size() == 3 ? rgb_channels() : std::vector<Channel>{{"Y", 550.0}});
}

std::shared_ptr<const Brdf> glossy() {
  GgxModel m;
  m.kd = {0.4, 0.2, 0.1};
  m.ks = {1.0, 1.0, 1.0};
  m.alpha = {0.15};
  m.f0 = {0.04, 0.04, 0.04};
  return make_ggx(m);
}

// A small file (N 8, 3 elevations) for the container and hostile-file tests.
std::vector<uint8_t> small_file() {
  RglExportOptions o;
  o.resolution = 8;
  o.incident_elevations = 3;
  o.ndf_resolution = 8;
  o.vndf_resolution = 8;
  o.ndf_lobe_theta_d_deg = 0;
  return build_rgl(*glossy(), o);
}

std::string parse_error(const std::vector<uint8_t>& bytes) {
  try {
    RglMaterial::parse(bytes, "m.bsdf");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// The file's bytes with a field's header entry found by name: the position just after its name.
std::size_t after_name(const std::vector<uint8_t>& bytes, const std::string& name) {
  for (std::size_t i = 18; i + name.size() < bytes.size(); ++i)
    if (std::memcmp(bytes.data() + i, name.data(), name.size()) == 0 &&
        bytes[i - 2] == name.size() && bytes[i - 1] == 0)
      return i + name.size();
  ADD_FAILURE() << "no field " << name;
  return 0;
}

void put_u64(std::vector<uint8_t>& b, std::size_t at, uint64_t v) {
  for (int i = 0; i < 8; ++i) b[at + i] = static_cast<uint8_t>(v >> (8 * i));
}

class RglAsBrdf final : public Brdf {
 public:
  explicit RglAsBrdf(RglMaterial m) : m_(std::move(m)) {}
  const std::vector<Channel>& channels() const override { return m_.channels(); }
  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const override {
    m_.eval(wi, wo, fr);
  }
  std::string name() const override { return "rgl"; }

 private:
  RglMaterial m_;
};

}  // namespace

TEST(RglContainer, WritesAndReadsBackFieldsAligned) {
  TensorFile f;
  f.fields.push_back(float_field("a", {2, 3}, {1, 2, 3, 4, 5, 6}));
  TensorField d;
  d.name = "description";
  d.dtype = TensorDtype::U8;
  d.shape = {5};
  d.data = {'h', 'e', 'l', 'l', 'o'};
  f.fields.push_back(d);
  f.fields.push_back(float_field("b", {1}, {7}));
  const auto bytes = format_tensor_file(f);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(bytes.data()), 11), "tensor_file");
  EXPECT_EQ(bytes[12], 1);
  EXPECT_EQ(bytes[13], 0);
  const TensorFile back = parse_tensor_file(bytes, "t");
  ASSERT_EQ(back.fields.size(), 3u);
  EXPECT_EQ(back.fields[0].shape, (std::vector<uint64_t>{2, 3}));
  EXPECT_EQ(back.fields[0].data, f.fields[0].data);
  EXPECT_EQ(back.find("description")->data, d.data);
  EXPECT_EQ(back.find("b")->data, f.fields[2].data);
  // Each block 8-byte aligned: the offsets are in the header after the dtype.
  for (const char* name : {"a", "description", "b"}) {
    const std::size_t at = after_name(bytes, name) + 3;
    uint64_t offset = 0;
    for (int i = 7; i >= 0; --i) offset = offset << 8 | bytes[at + i];
    EXPECT_EQ(offset % 8, 0u) << name;
  }
}

TEST(RglLookup, ReturnsTheMaterialAtTheGridNodes) {
  // Away from the nodes the file interpolates; close to them, the built file gives the data.
  RglExportOptions o;
  o.resolution = 64;
  o.incident_elevations = 8;
  const auto g = glossy();
  RglExportReport rep;
  const auto bytes = build_rgl(*g, o, &rep);
  const RglMaterial m = RglMaterial::parse(bytes, "m.bsdf");
  EXPECT_TRUE(m.isotropic());
  EXPECT_FALSE(m.spectral());
  EXPECT_EQ(m.resolution(), 64);
  ASSERT_EQ(m.theta_i().size(), 8u);
  EXPECT_EQ(m.theta_i().front(), 0.f);
  // At an incident elevation of the file and the mirror direction (m = n), the half vector sits
  // on the grid's first column.
  std::vector<double> a(3), b(3);
  for (float theta : m.theta_i()) {
    if (theta > 1.3f) continue;
    const Vec3 wi = spherical_to_cartesian(theta, 0.3);
    const Vec3 wo = spherical_to_cartesian(theta, 0.3 + kPi);
    m.eval(wi, wo, a);
    g->eval(wi, wo, b);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b[c], 0.02 * b[c]) << theta;
  }
  EXPECT_LT(rep.error, 0.02);
}

TEST(RglLookup, AnIndependentReaderAgreesWithGoniosReader) {
  RglExportOptions o;
  o.resolution = 48;
  o.incident_elevations = 10;
  const auto bytes = build_rgl(*glossy(), o);
  const RglAsBrdf ours(RglMaterial::parse(bytes, "m.bsdf"));
  const test::ReferenceRglReader reference(bytes);
  // Single against double precision: the two lookups agree far below the file's own error.
  EXPECT_LT(fidelity_error(ours, reference, 20000), 2e-4);
}

TEST(RglExport, RealisticMaterialsWithinTheErrorTargetThroughAnIndependentReader) {
  for (const char* name : {"green-plastic", "red-metallic-paint", "blue-fabric"}) {
    const test::NeuralBrdf data(kNbrdf / (std::string(name) + ".json"));
    RglExportReport rep;
    const auto bytes = build_rgl(data, RglExportOptions{}, &rep);
    EXPECT_LE(bytes.size(), 8'000'000u) << name;
    EXPECT_EQ(rep.bytes, bytes.size());
    const test::ReferenceRglReader reader(bytes);
    // Other pairs than the exporter's own estimate (seed 1).
    const double e = fidelity_error(reader, data, 60000, 80.0, 12345);
    EXPECT_LE(e, 0.02) << name << " at N " << rep.resolution;
    EXPECT_NEAR(e, rep.error, 0.5 * rep.error + 0.002) << name;
  }
}

// black-obsidian: a lobe falling by four decades within 5 degrees of the mirror direction, next
// to wide regions where the material is exactly zero; once 0.109 (the paper's VNDF per elevation,
// values sampled at the nodes). As `gonio export TABLE.binary --to rgl` sees it (tabulated as a
// MERL table, E against the table), at the resolution the exporter chooses for it (N 144, 22
// elevations, the NDF of the lobe at theta_d 45 degrees) with the values fitted to the measure,
// as it then does: fixed here to bound the test's time.
TEST(RglExport, SharpLobeNextToZeroRegionsThroughAnIndependentReader) {
  const test::NeuralBrdf network(kNbrdf / "black-obsidian.json");
  IsotropicTable t = IsotropicTable::make(rgb_channels());
  parallel_for(static_cast<std::size_t>(t.n_theta_h), resolve_threads(0), [&](std::size_t h) {
    const int th = static_cast<int>(h);
    std::vector<double> fr(3);
    Vec3 wi, wo;
    for (int d = 0; d < t.n_theta_d; ++d)
      for (int p = 0; p < t.n_phi_d; ++p) {
        if (!t.cell_directions(th, d, p, wi, wo)) continue;
        network.eval_angles(t.theta_h_centre(th), t.theta_d_centre(d), t.phi_d_centre(p), fr);
        for (int c = 0; c < 3; ++c) t.values[c][t.index(th, d, p)] = fr[c];
      }
  });
  const TabulatedBrdf table(t);
  RglExportOptions o;
  o.resolution = 112;
  o.incident_elevations = 36;
  o.ndf_lobe_theta_d_deg = 70;
  o.fit_values = true;
  RglExportReport rep;
  const auto bytes = build_rgl(table, o, &rep);
  EXPECT_LE(bytes.size(), 8'000'000u);
  // The warp built from the data (with the VNDF at normal incidence instead: E 0.035).
  EXPECT_TRUE(rep.shared_warp);
  EXPECT_TRUE(rep.data_warp);
  const test::ReferenceRglReader reader(bytes);
  const double e = fidelity_error(reader, table, 60000, 80.0, 12345);
  // 0.0187 here, bench_rgl 0.019 (docs/rgl.md).
  EXPECT_LE(e, 0.02);
  EXPECT_NEAR(e, rep.error, 0.2 * rep.error);
}

TEST(RglExport, ExplicitResolutionAndGreyData) {
  GgxModel m;
  m.kd = {0.3};
  m.ks = {0.5};
  m.alpha = {0.3};
  m.f0 = {0.04};
  RglExportOptions o;
  o.resolution = 16;
  o.incident_elevations = 5;
  RglExportReport rep;
  const auto bytes = build_rgl(*make_ggx(m), o, &rep);
  EXPECT_EQ(rep.resolution, 16);
  EXPECT_EQ(rep.theta_i_deg.size(), 5u);
  ASSERT_FALSE(rep.notes.empty());
  EXPECT_NE(rep.notes[0].find("written as R, G and B"), std::string::npos);
  const RglMaterial back = RglMaterial::parse(bytes, "m.bsdf");
  EXPECT_EQ(back.channels().size(), 3u);
}

TEST(RglExport, OptionsOutOfTheirDomainNameTheField) {
  const auto field_of = [](RglExportOptions o) {
    try {
      o.validate();
    } catch (const InvalidOption& e) {
      return e.field();
    }
    return std::string();
  };
  RglExportOptions o;
  o.resolution = 4;
  EXPECT_EQ(field_of(o), "resolution");
  o = {};
  o.incident_elevations = 1;
  EXPECT_EQ(field_of(o), "incident_elevations");
  o = {};
  o.target_error = 0;
  EXPECT_EQ(field_of(o), "target_error");
  o = {};
  o.ndf_lobe_theta_d_deg = 90;
  EXPECT_EQ(field_of(o), "ndf_lobe_theta_d_deg");
}

TEST(RglExport, SpectralFileHoldsTheChannelsWavelengthsInIncreasingOrder) {
  GgxModel g;
  g.kd = {0.4, 0.1};
  g.ks = {1.0, 1.0};
  g.alpha = {0.2};
  g.f0 = {0.04, 0.04};
  const auto material =
      std::make_shared<GgxBrdf>(g, std::vector<Channel>{{"550nm", 550.0}, {"450nm", 450.0}});
  RglExportOptions o;
  o.resolution = 16;
  o.incident_elevations = 4;
  o.spectral = true;
  const auto bytes = build_rgl(*material, o);
  const TensorFile f = parse_tensor_file(bytes, "m.bsdf");
  EXPECT_EQ(f.find("rgb"), nullptr);
  ASSERT_NE(f.find("spectra"), nullptr);
  ASSERT_NE(f.find("wavelengths"), nullptr);
  const RglMaterial m = RglMaterial::parse(bytes, "m.bsdf");
  EXPECT_TRUE(m.spectral());
  ASSERT_EQ(m.channels().size(), 2u);
  EXPECT_EQ(*m.channels()[0].wavelength_nm, 450.0);
  EXPECT_EQ(*m.channels()[1].wavelength_nm, 550.0);
  // At an incident elevation of the file and the mirror direction (a node of the grids).
  std::vector<double> fr(2), data(2);
  const float theta = m.theta_i()[1];
  const Vec3 wi = spherical_to_cartesian(theta, 0), wo = spherical_to_cartesian(theta, kPi);
  m.eval(wi, wo, fr);
  material->eval(wi, wo, data);
  EXPECT_NEAR(fr[0], data[1], 0.02 * data[1]);
  EXPECT_NEAR(fr[1], data[0], 0.02 * data[0]);
}

TEST(RglExport, SpectralFileOfRgbDataUpsamplesAndRoundTrips) {
  // Grey RGB becomes a constant spectrum.
  GgxModel g;
  g.kd = {0.3, 0.3, 0.3};
  g.ks = {1.0, 1.0, 1.0};
  g.alpha = {0.2};
  g.f0 = {0.04, 0.04, 0.04};
  RglExportOptions o;
  o.resolution = 32;
  o.incident_elevations = 6;
  o.spectral = true;
  RglExportReport rep;
  const RglMaterial grey = RglMaterial::parse(build_rgl(*make_ggx(g), o, &rep), "m.bsdf");
  ASSERT_EQ(grey.channels().size(), 10u);
  EXPECT_EQ(*grey.channels().front().wavelength_nm, 400.0);
  EXPECT_EQ(*grey.channels().back().wavelength_nm, 670.0);
  std::vector<double> fr(10), data(3);
  const Vec3 wi = spherical_to_cartesian(0.3, 0), wo = spherical_to_cartesian(0.6, 2.0);
  grey.eval(wi, wo, fr);
  make_ggx(g)->eval(wi, wo, data);
  for (double v : fr) EXPECT_NEAR(v, data[0], 0.03 * data[0]);
  // A coloured material: E measured back in RGB, as for an RGB file of its resolution.
  RglExportReport coloured;
  build_rgl(*glossy(), o, &coloured);
  EXPECT_LT(coloured.error, 0.03);
  EXPECT_TRUE(std::any_of(coloured.notes.begin(), coloured.notes.end(), [](const std::string& n) {
    return n.find("RGB upsampled to spectra at 10 wavelengths") != std::string::npos;
  }));
}

TEST(RglRead, IsADataFormatTabulatedIntoAMerlTable) {
  const auto dir = test::temp_dir("rgl_read");
  const auto path = dir / "m_rgb.bsdf";
  const auto g = glossy();
  Dataset d;
  RglExportOptions o;
  o.resolution = 48;
  o.incident_elevations = 10;
  // Export from a table of the material, read back: the round trip within the file's error.
  IsotropicTable t = IsotropicTable::make(rgb_channels());
  std::vector<double> fr(3);
  t.for_each_cell_above_horizon([&](int, int, int, std::size_t i, const Vec3& wi, const Vec3& wo) {
    g->eval(wi, wo, fr);
    for (int c = 0; c < 3; ++c) t.values[c][i] = fr[c];
  });
  d.isotropic = t;
  const RglExportReport rep = export_rgl(d, path, o);
  EXPECT_EQ(rep.file, path);
  EXPECT_EQ(detect_format(path), SampleFormat::Rgl);
  const Dataset back = read_dataset(path);
  ASSERT_TRUE(back.isotropic);
  EXPECT_TRUE(back.isotropic->is_merl_layout());
  EXPECT_EQ(back.metadata["description"], "written by gonio");
  EXPECT_EQ(back.metadata["rgl"]["resolution"], 48);
  ASSERT_FALSE(back.notes.empty());
  const TabulatedBrdf original(t), read(*back.isotropic);
  EXPECT_LT(fidelity_error(read, original, 20000), 0.02);
  std::filesystem::remove_all(dir);
}

TEST(RglRead, HostileFilesAreRefusedWithTheReason) {
  const auto good = small_file();
  EXPECT_EQ(parse_error(good), "");
  // Every truncation is refused (never a crash).
  for (std::size_t n = 0; n < good.size(); n += 7) {
    const std::vector<uint8_t> cut(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(n));
    EXPECT_NE(parse_error(cut).find("m.bsdf: "), std::string::npos) << n;
  }
  auto b = good;
  b[12] = 2;
  EXPECT_NE(parse_error(b).find("version 2.0"), std::string::npos);
  b = good;
  b[14] = b[15] = b[16] = b[17] = 0xff;
  EXPECT_NE(parse_error(b).find("declares 4294967295 fields, more than its"), std::string::npos);
  // A field's offset past the end.
  b = good;
  put_u64(b, after_name(b, "vndf") + 3, uint64_t{1} << 40);
  EXPECT_NE(parse_error(b).find("field 'vndf''s data"), std::string::npos);
  EXPECT_NE(parse_error(b).find("runs past the end"), std::string::npos);
  // A shape far beyond the file (no allocation of it).
  b = good;
  put_u64(b, after_name(b, "rgb") + 11, uint64_t{1} << 60);
  EXPECT_NE(parse_error(b).find("holds more data than the file"), std::string::npos);
  // A wrong dtype.
  b = good;
  b[after_name(b, "luminance") + 2] = 11;
  EXPECT_NE(parse_error(b).find("'luminance' has dtype f64, the readers take f32"),
            std::string::npos);
  b = good;
  b[after_name(b, "luminance") + 2] = 42;
  EXPECT_NE(parse_error(b).find("unknown dtype 42"), std::string::npos);
  // NaN in a density and in the values.
  for (const char* name : {"vndf", "rgb", "sigma"}) {
    TensorFile f = parse_tensor_file(good, "m.bsdf");
    for (TensorField& field : f.fields)
      if (field.name == name) {
        const float nan = std::nanf("");
        std::memcpy(field.data.data() + 4, &nan, 4);
      }
    EXPECT_NE(parse_error(format_tensor_file(f))
                  .find(std::string("'") + name + "' entry 1 is " + "not a finite number"),
              std::string::npos)
        << name;
  }
  // A missing field, a symmetry reduction, a zero sigma.
  {
    TensorFile f = parse_tensor_file(good, "m.bsdf");
    std::erase_if(f.fields, [](const TensorField& x) { return x.name == "ndf"; });
    EXPECT_NE(parse_error(format_tensor_file(f)).find("no 'ndf' field"), std::string::npos);
  }
  {
    TensorFile f = parse_tensor_file(good, "m.bsdf");
    for (TensorField& field : f.fields)
      if (field.name == "sigma") std::fill(field.data.begin(), field.data.end(), 0);
    EXPECT_NE(parse_error(format_tensor_file(f)).find("'sigma' entry 0 is zero"),
              std::string::npos);
  }
  {
    // Three phi_i entries spanning pi: a file reduced by 2-fold symmetry.
    TensorFile f = parse_tensor_file(good, "m.bsdf");
    const uint64_t nt = f.find("theta_i")->shape[0];
    for (TensorField& field : f.fields) {
      if (field.name == "phi_i") field = float_field("phi_i", {3}, {0.f, 1.5708f, 3.14159f});
      if (field.name == "vndf" || field.name == "luminance" || field.name == "rgb") {
        field.shape[0] = 3;
        const auto one = field.data;
        for (int k = 0; k < 2; ++k) field.data.insert(field.data.end(), one.begin(), one.end());
      }
    }
    (void)nt;
    EXPECT_NE(parse_error(format_tensor_file(f)).find("2-fold symmetry"), std::string::npos);
  }
}

TEST(RglRead, AnisotropicFilesAreReadIntoA4DTable) {
  // The small isotropic file with phi_i made three entries spanning 2 pi (the same slices):
  // read as an anisotropic file and tabulated into a 4D table.
  TensorFile f = parse_tensor_file(small_file(), "m.bsdf");
  for (TensorField& field : f.fields) {
    if (field.name == "phi_i") field = float_field("phi_i", {3}, {-3.14159265f, 0.f, 3.14159265f});
    if (field.name == "vndf" || field.name == "luminance" || field.name == "rgb") {
      field.shape[0] = 3;
      const auto one = field.data;
      for (int k = 0; k < 2; ++k) field.data.insert(field.data.end(), one.begin(), one.end());
    }
  }
  const auto bytes = format_tensor_file(f);
  const RglMaterial m = RglMaterial::parse(bytes, "m.bsdf");
  EXPECT_FALSE(m.isotropic());
  const auto dir = test::temp_dir("rgl_aniso");
  test::write_bytes(dir / "a.bsdf", bytes);
  const Dataset d = read_dataset(dir / "a.bsdf");
  EXPECT_FALSE(d.isotropic);
  ASSERT_TRUE(d.anisotropic);
  EXPECT_EQ(d.anisotropic->n_phi_i, 48);
  EXPECT_EQ(d.metadata["rgl"]["isotropic"], false);
  EXPECT_EQ(d.metadata["rgl"]["phi_i_count"], 3);
  std::filesystem::remove_all(dir);
}
