// Codec tests: precision guarantees on random data, validity preserved, corrupted payloads.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "gonio/core/error.hpp"
#include "gonio/store/codec.hpp"
#include "store_test_util.hpp"

using namespace gonio::store;

namespace fs = std::filesystem;

using namespace gonio;

namespace {

IsotropicTable random_table(int nh, int nd, int np, bool sigma, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  IsotropicTable t =
      IsotropicTable::make({{"R", 630.0}, {"X", std::nullopt}}, nh, nd, np, ThetaHMapping::Linear);
  if (sigma) t.sigma.assign(2, std::vector<double>(t.cells(), 0.0));
  for (int c = 0; c < 2; ++c)
    for (std::size_t i = 0; i < t.cells(); ++i) {
      const double r = u(rng);
      if (r < 0.1) continue;  // invalid
      if (r < 0.15) {
        t.values[c][i] = 0.0;
        continue;
      }
      t.values[c][i] = std::exp(-12 + 20 * u(rng));  // 6e-6 .. 3e3
      if (sigma) t.sigma[c][i] = t.values[c][i] * (0.001 + 0.05 * u(rng));
    }
  return t;
}

}  // namespace

TEST(Codec, RandomTableKeepsDeclaredPrecision) {
  for (double precision : {1e-4, 2.5e-4, 1e-2}) {
    const IsotropicTable t = random_table(7, 11, 13, false, 3);
    EncodeOptions o;
    o.precision = precision;
    PrecisionInfo info;
    const auto bytes = encode_table(t, o, &info);
    const IsotropicTable back = decode_isotropic_table(bytes, "mem");
    ASSERT_EQ(back.n_theta_h, 7);
    ASSERT_EQ(back.theta_h_mapping, ThetaHMapping::Linear);
    ASSERT_EQ(back.channels, t.channels);
    double worst = 0;
    for (int c = 0; c < 2; ++c)
      for (std::size_t i = 0; i < t.cells(); ++i) {
        const double a = t.values[c][i], b = back.values[c][i];
        ASSERT_EQ(cell_valid(a), cell_valid(b)) << i;
        if (!cell_valid(a)) continue;
        if (a == 0) {
          ASSERT_EQ(b, 0.0);
          continue;
        }
        worst = std::max(worst, std::abs(b - a) / a);
      }
    EXPECT_LE(worst, precision);
    EXPECT_GT(worst, precision * 0.3);  // the quantiser really uses the allowance
    EXPECT_LE(info["value_max_relative_error"][0].get<double>(), precision);
  }
}

TEST(Codec, SigmaDecidesTheStep) {
  const IsotropicTable t = random_table(5, 9, 16, true, 5);
  const auto bytes = encode_table(t, {}, nullptr);
  const IsotropicTable back = decode_isotropic_table(bytes, "mem");
  ASSERT_TRUE(back.has_sigma());
  for (int c = 0; c < 2; ++c)
    for (std::size_t i = 0; i < t.cells(); ++i) {
      const double a = t.values[c][i];
      if (!(a > 0)) continue;
      // Rounding to a step of at most sigma/4 leaves at most sigma/8.
      EXPECT_LE(std::abs(back.values[c][i] - a), t.sigma[c][i] / 8 * (1 + 1e-9));
      EXPECT_NEAR(back.sigma[c][i] / t.sigma[c][i], 1.0, kSigmaRelativePrecision * (1 + 1e-6));
    }
}

TEST(Codec, SmoothTableCompresses) {
  const IsotropicTable t = test::glossy_table(30, 30, 60);
  EncodeOptions o;
  o.precision = 2.5e-4;
  const auto bytes = encode_table(t, o);
  // 30*30*60*3 float64 values are 1.3 MB; the coded table is far smaller.
  EXPECT_LT(bytes.size(), 30u * 30 * 60 * 3 * 8 / 40);
}

TEST(Codec, AnisotropicRoundTrip) {
  AnisotropicTable t = AnisotropicTable::make({{"Y", std::nullopt}}, 4, 6, 5, 8);
  for (std::size_t i = 0; i < t.cells(); ++i) t.values[0][i] = i % 7 == 0 ? -1 : 0.1 + 0.01 * i;
  const auto back = decode_anisotropic_table(encode_table(t, {}), "mem");
  ASSERT_EQ(back.n_phi_o, 8);
  for (std::size_t i = 0; i < t.cells(); ++i) {
    if (!cell_valid(t.values[0][i])) {
      EXPECT_FALSE(cell_valid(back.values[0][i]));
      continue;
    }
    EXPECT_NEAR(back.values[0][i], t.values[0][i], t.values[0][i] * kDefaultPrecision);
  }
}

TEST(Codec, SamplesRoundTripWithinPrecision) {
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(0, 1);
  for (bool with_sigma : {false, true}) {
    SampleSet s(rgb_channels(), with_sigma);
    s.set_allow_negative(true);
    for (int i = 0; i < 500; ++i) {
      const DirectionPair d{u(rng) * kPi / 2, u(rng) * 2 * kPi, u(rng) * kPi / 2, u(rng) * 2 * kPi};
      std::vector<double> v(3), sg(3);
      for (int c = 0; c < 3; ++c) {
        v[c] = (u(rng) - 0.1) * 10;
        if (i == 3) v[c] = 0;
        sg[c] = i == 4 ? 0.0 : std::abs(v[c]) * 0.02 + 1e-3;
      }
      s.push_back(d, v, with_sigma ? std::span<const double>(sg) : std::span<const double>{});
    }
    EncodeOptions o;
    o.angle_step = 1e-5;
    PrecisionInfo info;
    const SampleSet b = decode_samples(encode_samples(s, o, &info), "mem");
    ASSERT_EQ(b.size(), s.size());
    // The kept sigma lies within the reported precision of the input's, below it.
    const double sp = with_sigma ? info["sigma_relative_precision"].get<double>() : 0.0;
    for (std::size_t i = 0; i < s.size() && with_sigma; ++i)
      for (int c = 0; c < 3; ++c) {
        const double a = s.sigma(c)[i], k = b.sigma(c)[i];
        EXPECT_LE(k, a) << i;
        EXPECT_GE(k, a * (1 - sp)) << i;
      }
    EXPECT_TRUE(b.allow_negative());
    EXPECT_EQ(b.has_sigma(), with_sigma);
    for (std::size_t i = 0; i < s.size(); ++i) {
      EXPECT_LE(std::abs(b.theta_i()[i] - s.theta_i()[i]), 0.5e-5 + 1e-15);
      EXPECT_LE(std::abs(b.phi_o()[i] - s.phi_o()[i]), 0.5e-5 + 1e-12);
      for (int c = 0; c < 3; ++c) {
        const double a = s.value(c)[i], r = b.value(c)[i];
        if (with_sigma) {
          EXPECT_LE(std::abs(r - a), s.sigma(c)[i] / 8 + 1e-15) << i;
          if (s.sigma(c)[i] == 0) {
            EXPECT_EQ(r, a);
          }
        } else {
          EXPECT_LE(std::abs(r - a), std::abs(a) * kDefaultPrecision) << i;
        }
      }
    }
  }
}

namespace {

constexpr const char* kFollowsStep =
    "one log step per channel, with a half-step refinement at every cell whose rounding would "
    "exceed an eighth of its sigma";
constexpr const char* kUnitsStep = "a quarter of each cell's kept sigma";

// Truncations of a good table payload are all detected; flipped bits give a clean error or a
// table of the declared shape (the store file's checksum catches the rest).
void expect_corruption_handled(const std::vector<uint8_t>& good, const IsotropicTable& shape) {
  for (std::size_t n = 0; n < good.size(); n += std::max<std::size_t>(1, good.size() / 97)) {
    std::vector<uint8_t> cut(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(n));
    EXPECT_THROW(decode_isotropic_table(cut, "cut.exr"), Error) << n;
  }
  try {
    decode_isotropic_table(std::vector<uint8_t>(good.begin(), good.begin() + 20), "cut.exr");
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cut.exr"), std::string::npos);
  }
  std::mt19937 rng(1);
  int errors = 0;
  for (int k = 0; k < 300; ++k) {
    auto bad = good;
    bad[rng() % bad.size()] ^= static_cast<uint8_t>(1u << (rng() % 8));
    try {
      const auto b = decode_isotropic_table(bad, "flip");
      ASSERT_EQ(b.values.size(), 3u);
      ASSERT_EQ(b.values[0].size(), shape.cells());
      ASSERT_EQ(b.sigma.size(), shape.sigma.size());
      for (const auto& sg : b.sigma)
        for (double v : sg) ASSERT_GE(v, 0.0);
    } catch (const Error&) {
      ++errors;
    }
  }
  EXPECT_GT(errors, 100);
}

}  // namespace

TEST(Codec, ASigmaBelowTheValuesResolutionKeepsTheValueExactly) {
  SampleSet s(rgb_channels(), true);
  const std::vector<double> v = {0.5, 0.25, 1e300}, sg = {1e-20, 0.01, 1e-10};
  s.push_back({0.3, 0.0, 0.4, kPi}, v, sg);
  const SampleSet b = decode_samples(encode_samples(s, {}), "mem");
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(b.value(0)[0], 0.5);  // exact, its sigma below what a double resolves
  EXPECT_EQ(b.sigma(0)[0], 0.0);
  EXPECT_EQ(b.value(2)[0], 1e300);
  EXPECT_LE(std::abs(b.value(1)[0] - 0.25), 0.01 / 8);
  EXPECT_GT(b.sigma(1)[0], 0.0);
}

TEST(Codec, CorruptPayloadsGiveErrorsNotCrashes) {
  const IsotropicTable t = test::glossy_table(6, 8, 12);
  const auto good = encode_table(t, {});
  expect_corruption_handled(good, t);
  // Absurd dimensions are refused before allocating.
  auto huge = good;
  for (int k = 5; k < 17; ++k) huge[k] = 0xff;
  huge[7] = 0;
  huge[8] = 0;
  EXPECT_THROW(decode_isotropic_table(huge, "huge"), Error);
}

TEST(Codec, CorruptPayloadsWithSigmaGiveErrorsNotCrashes) {
  // Sigma following the values (sigma mode 3) and in its own grid (mode 2).
  IsotropicTable follows = test::glossy_table(6, 8, 16, 0.01, 3);
  for (std::size_t i = 0; i < follows.cells(); ++i)
    for (int c = 0; c < 3; ++c) {
      const double k = 1.0 + 0.6 * std::cos(0.4 * static_cast<double>(i % 16) + 0.01 * i);
      follows.values[c][i] *= k;
      follows.sigma[c][i] *= k;
    }
  IsotropicTable units = test::glossy_table(6, 8, 16);
  units.sigma.assign(3, std::vector<double>(units.cells(), 0.0));
  std::mt19937_64 rng(4);
  std::normal_distribution<double> g(0, 1);
  for (int c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < units.cells(); ++i)
      if (units.values[c][i] > 0) {
        units.sigma[c][i] = 0.01;
        units.values[c][i] = std::max(1e-6, units.values[c][i] + 0.01 * g(rng));
      }
  for (const IsotropicTable* t : {&follows, &units}) {
    PrecisionInfo info;
    const auto good = encode_table(*t, {}, &info);
    EXPECT_EQ(info["value_step"], t == &follows ? kFollowsStep : kUnitsStep);
    expect_corruption_handled(good, *t);
  }
}

TEST(Codec, SampleCountMustBeJustified) {
  SampleSet s(rgb_channels(), false);
  const double v[3] = {1, 2, 3};
  s.push_back({0.1, 0.2, 0.3, 0.4}, v);
  auto bytes = encode_samples(s, {});
  // Forge a sample count of 2^40.
  for (int k = 0; k < 8; ++k) bytes[5 + k] = k == 5 ? 1 : 0;
  EXPECT_THROW(decode_samples(bytes, "forged"), Error);
  // A count whose product with the channel count wraps around 2^64 is refused as well.
  const uint64_t wrap = (~uint64_t{0}) / 7 + 1;  // 7 = 4 angles + 3 channels
  for (int k = 0; k < 8; ++k) bytes[5 + k] = static_cast<uint8_t>(wrap >> (8 * k));
  try {
    (void)decode_samples(bytes, "forged.exr");
    FAIL() << "accepted a forged sample count";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("forged.exr"), std::string::npos) << e.what();
  }
}

TEST(Codec, ConstantMerlTableCodesTinyAndDecodes) {
  // A Lambertian table: every valid cell holds the same value, so residuals cost almost nothing
  // and the payload is far smaller than the cell count; the size limits must still accept it.
  IsotropicTable t = IsotropicTable::make(rgb_channels());
  t.for_each_cell_above_horizon([&](int, int, int, std::size_t i, const Vec3&, const Vec3&) {
    for (int c = 0; c < 3; ++c) t.values[c][i] = (0.2 + 0.1 * c) / kPi;
  });
  const auto bytes = encode_table(t, {});
  EXPECT_LT(bytes.size(), 64u * 1024);
  const IsotropicTable back = decode_isotropic_table(bytes, "lambert.exr");
  for (int c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < t.cells(); i += 97) {
      ASSERT_EQ(cell_valid(t.values[c][i]), cell_valid(back.values[c][i])) << i;
      if (cell_valid(t.values[c][i])) {
        ASSERT_NEAR(back.values[c][i], t.values[c][i], t.values[c][i] * kDefaultPrecision);
      }
    }
}

namespace {

// Every value within sigma/8 of the input and every kept sigma within the precision the encoder
// reports (zero where the input's is zero); returns the encoder's report.
PrecisionInfo check_sigma_bounds(const IsotropicTable& t) {
  PrecisionInfo info;
  const auto bytes = encode_table(t, {}, &info);
  const IsotropicTable back = decode_isotropic_table(bytes, "mem");
  const double sp = info["sigma_relative_precision"].get<double>();
  EXPECT_LE(sp, kSigmaRelativePrecision);
  EXPECT_GE(sp, kSigmaRelativePrecision / 4);
  for (std::size_t c = 0; c < t.values.size(); ++c)
    for (std::size_t i = 0; i < t.cells(); ++i) {
      const double a = t.values[c][i];
      if (!cell_valid(a)) {
        EXPECT_FALSE(cell_valid(back.values[c][i]));
        continue;
      }
      if (!(a > 0)) {
        EXPECT_EQ(back.values[c][i], 0.0) << c << " " << i;
      } else {
        EXPECT_LE(std::abs(back.values[c][i] - a), t.sigma[c][i] / 8 * (1 + 1e-9)) << c << " " << i;
      }
      if (t.sigma[c][i] > 0) {
        EXPECT_NEAR(back.sigma[c][i] / t.sigma[c][i], 1.0, sp * (1 + 1e-6)) << c << " " << i;
      } else {
        EXPECT_EQ(back.sigma[c][i], 0.0) << c << " " << i;
      }
    }
  return info;
}

// A table without sigma through encode and decode at `precision`: every value within it.
void round_trip(const IsotropicTable& t, double precision) {
  EncodeOptions o;
  o.precision = precision;
  const IsotropicTable back = decode_isotropic_table(encode_table(t, o), "mem");
  for (int c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < t.cells(); ++i) {
      const double a = t.values[c][i];
      ASSERT_EQ(cell_valid(a), cell_valid(back.values[c][i])) << t.n_phi_d << " " << i;
      if (a > 0) {
        ASSERT_LE(std::abs(back.values[c][i] - a), a * precision) << t.n_phi_d << " " << i;
      }
    }
}

}  // namespace

TEST(Codec, ValuesSpanningMoreThanTheDoubleRangeKeepTheirPrecision) {
  // exp(q step) of the smallest integer times exp of the offsets would overflow (or lose the
  // precision of a subnormal) when one channel holds both ends of the double range: here a
  // subnormal cell among ordinary values, and 1e-200 beside 1e200 (the two-table decoder).
  IsotropicTable t = test::glossy_table(12, 16, 24);
  t.values[0][30] = 1e-300;
  t.values[0][31] = 1e-310;
  t.values[1][40] = 1e-200;
  t.values[1][41] = 1e200;
  round_trip(t, 1e-4);
  IsotropicTable narrow = test::glossy_table(12, 16, 24);
  narrow.values[2][5] = 1e-250;  // one table of exp over the range (span below 2^16 steps)
  round_trip(narrow, 0.3);
}

TEST(Codec, NarrowTablesRoundTripThroughTheGenericDecoder) {
  // Up to 7 columns every cell takes the decoder's per-cell path (the row-at-a-time one needs
  // more): a slowly varying table (residuals below one step: the fraction residual model), a
  // glossy one, and a noisy one with sigma.
  for (int np : {1, 2, 5, 7}) {
    IsotropicTable gentle = IsotropicTable::make(rgb_channels(), 20, 24, np);
    for (int c = 0; c < 3; ++c)
      for (std::size_t i = 0; i < gentle.cells(); ++i)
        gentle.values[c][i] = 0.3 + 0.1 * c + 0.1 * std::sin(0.002 * static_cast<double>(i));
    round_trip(gentle, 1e-2);
    round_trip(test::glossy_table(12, 16, np), 2.5e-4);
    check_sigma_bounds(test::glossy_table(12, 16, np, 0.01, 7));
  }
}

// A glossy table with 1% multiplicative noise (sigma 1% of the noise-free value), both varying
// along every axis: a table for sigma mode 3.
IsotropicTable multiplicative_noise_table(int nh = 16, int nd = 24, int np = 48) {
  IsotropicTable t = test::glossy_table(nh, nd, np, 0.01, 3);
  for (int h = 0; h < t.n_theta_h; ++h)
    for (int d = 0; d < t.n_theta_d; ++d)
      for (int p = 0; p < t.n_phi_d; ++p) {
        const double f = 1.0 + 0.6 * std::cos(2.0 * t.phi_d_centre(p) + 0.1 * h + 0.05 * d);
        for (int c = 0; c < 3; ++c) {
          t.values[c][t.index(h, d, p)] *= f;
          t.sigma[c][t.index(h, d, p)] *= f;
        }
      }
  return t;
}

TEST(Codec, SigmaFollowsTheValuesUnderMultiplicativeNoise) {
  // Sigma a fixed fraction of a value that varies along every axis: sigma is predicted from the
  // decoded values and costs almost nothing, so the payload is hardly larger than the values
  // alone at the same step, and smaller than sigma coded as its own grid.
  const IsotropicTable t = multiplicative_noise_table();
  const PrecisionInfo info = check_sigma_bounds(t);
  ASSERT_EQ(info["value_step"], kFollowsStep);
  IsotropicTable plain = t;
  plain.sigma.clear();
  EncodeOptions po;
  po.precision = std::expm1(info["value_log_step"][0].get<double>() / 2) * (1 + 1e-9);
  const std::size_t with_sigma = encode_table(t, {}).size(),
                    without = encode_table(plain, po).size();
  EXPECT_LT(with_sigma, without * 1.05 + 64) << with_sigma << " vs " << without;
}

TEST(Codec, ACoarserValueStepRefinesTheCellsItWouldLeaveOutOfBounds) {
  // Sigma is 1% of the noise-free value, so cells with large positive noise need the finest
  // step. The encoder takes a coarser one and refines those cells by half a step: some decoded
  // values lie half-way between two steps, and every value keeps its sigma / 8 bound.
  const IsotropicTable t = multiplicative_noise_table();
  double finest = 1e9;
  for (std::size_t c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < t.cells(); ++i)
      if (t.values[c][i] > 0)
        finest = std::min(finest, std::log1p(t.sigma[c][i] / (4 * t.values[c][i])) * (1 - 1e-7));
  const PrecisionInfo info = check_sigma_bounds(t);
  ASSERT_EQ(info["value_step"], kFollowsStep);
  const IsotropicTable back = decode_isotropic_table(encode_table(t, {}), "mem");
  for (std::size_t c = 0; c < 3; ++c) {
    const double step = info["value_log_step"][c].get<double>();
    EXPECT_GT(step, finest * 1.005) << c;
    EXPECT_LT(step, finest * 2) << c;
    std::size_t halfway = 0, valid = 0;
    for (std::size_t i = 0; i < t.cells(); ++i) {
      if (!(back.values[c][i] > 0)) continue;
      ++valid;
      const double x = std::log(back.values[c][i]) / step;
      if (std::abs(x - std::floor(x) - 0.5) < 1e-6)
        ++halfway;
      else
        EXPECT_NEAR(x, std::round(x), 1e-6) << c << " " << i;
    }
    EXPECT_GT(halfway, 0u) << c;
    EXPECT_LT(halfway, valid / 100) << c;
  }
}

TEST(Codec, SlicesWhoseBestWeightsChangeAlongTheRowsRoundTrip) {
  // Finely sampled theta_d: the best predictor changes from the first rows to the horizon, and
  // the encoder gives such slices row-varying weights. A smooth GGX lobe with Fresnel (the
  // "fraction" residual model) and a noisy table (the centred one), every value within its
  // bound.
  IsotropicTable ggx = IsotropicTable::make(rgb_channels(), 16, 30, 60);
  ggx.for_each_cell_above_horizon(
      [&](int, int, int, std::size_t i, const Vec3& wi, const Vec3& wo) {
        const Vec3 h = (wi + wo).normalized();
        const double a2 = 0.15 * 0.15, k = h.z() * h.z() * (a2 - 1) + 1;
        const double d = a2 / (kPi * k * k) / (4 * wi.z() * wo.z() + 0.05);
        const double fresnel = 0.04 + 0.96 * std::pow(1 - std::max(0.0, wi.dot(h)), 5);
        for (int c = 0; c < 3; ++c)
          ggx.values[c][i] = (0.05 + 0.03 * c) / kPi + (0.9 - 0.2 * c) * fresnel * d;
      });
  round_trip(ggx, 2.5e-4);
  check_sigma_bounds(multiplicative_noise_table(6, 60, 90));
}

TEST(Codec, SigmaDriftingFromTheValuesIsCorrectedWithinItsPrecision) {
  // The sigma / value ratio wanders by a factor of 3 along phi_d and theta_h: the running ratio
  // needs many corrections, and each cell still holds both bounds.
  IsotropicTable t = test::glossy_table(12, 16, 64, 0.01, 5);
  for (std::size_t c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < t.cells(); ++i)
      t.sigma[c][i] *= 1.0 + 0.5 * std::sin(0.37 * static_cast<double>(i % 64) + 0.05 * i);
  check_sigma_bounds(t);
}

TEST(Codec, ConstantSigmaOverAWideRangeUsesSigmaUnits) {
  // An absolute sigma on values spanning decades: one log step per channel would be set by the
  // largest values, so each value is coded in quarter steps of its own sigma instead.
  IsotropicTable t = test::glossy_table(12, 16, 32);
  t.sigma.assign(3, std::vector<double>(t.cells(), 0.0));
  std::mt19937_64 rng(4);
  std::normal_distribution<double> g(0, 1);
  for (std::size_t c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < t.cells(); ++i)
      if (t.values[c][i] > 0) {
        t.sigma[c][i] = 0.01;
        t.values[c][i] = std::max(1e-6, t.values[c][i] + 0.01 * g(rng));
      }
  EXPECT_EQ(check_sigma_bounds(t)["value_step"], kUnitsStep);
}

TEST(Codec, ZeroValuesKeepTheirSigmaWhenSigmaFollowsTheValues) {
  IsotropicTable t = test::glossy_table(10, 16, 32, 0.01, 6);
  std::size_t zeros = 0;
  for (std::size_t i = 5; i < t.cells(); i += 37)
    if (t.values[0][i] > 0) {
      t.values[0][i] = 0.0;
      t.sigma[0][i] = (zeros++ % 2) ? 0.0 : 0.003 * (1 + i % 7);
    }
  ASSERT_GT(zeros, 20u);
  EXPECT_EQ(check_sigma_bounds(t)["value_step"], kFollowsStep);
}

TEST(Codec, LogStepModeKeepsItsBoundsWhenSomeSigmaIsMissing) {
  // One positive value without sigma: one log step per channel, the declared precision there,
  // and sigma as its own grid.
  IsotropicTable u = test::glossy_table(10, 12, 24, 0.01, 4);
  std::size_t zero_at = 0;
  while (!(u.values[1][zero_at] > 0)) ++zero_at;
  u.sigma[1][zero_at] = 0.0;
  PrecisionInfo logstep;
  const IsotropicTable back = decode_isotropic_table(encode_table(u, {}, &logstep), "logstep");
  EXPECT_TRUE(logstep.contains("value_log_step"));
  EXPECT_FALSE(logstep.contains("value_step"));
  for (int c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < u.cells(); ++i) {
      const double v = u.values[c][i];
      ASSERT_EQ(cell_valid(v), cell_valid(back.values[c][i]));
      if (!(v > 0)) continue;
      const double bound = u.sigma[c][i] > 0 ? u.sigma[c][i] / 8 : v * kDefaultPrecision;
      ASSERT_LE(std::abs(back.values[c][i] - v), bound * (1 + 1e-9)) << c << " " << i;
      if (u.sigma[c][i] > 0) {
        ASSERT_NEAR(back.sigma[c][i] / u.sigma[c][i], 1.0, kSigmaRelativePrecision * 1.000001);
      }
    }
}

TEST(Codec, SigmaJumpsBetweenNeighboursKeepTheBounds) {
  // Sigma changes by factors up to 100 from cell to cell: neighbour rescaling saturates.
  IsotropicTable t = test::glossy_table(8, 24, 48, 0.01, 4);
  std::mt19937 rng(9);
  for (auto& s : t.sigma)
    for (double& v : s) v *= std::pow(10.0, static_cast<double>(rng() % 5) / 2.0 - 1.0);
  check_sigma_bounds(t);
}

TEST(Codec, EarlierTableCodecVersionIsRefusedClearly) {
  auto bytes = encode_table(test::glossy_table(4, 6, 8), {});
  ASSERT_GT(bytes.size(), 5u);
  bytes[4] = 2;  // the version byte follows the 4-byte magic
  try {
    decode_isotropic_table(bytes, "old.exr");
    ADD_FAILURE() << "an earlier codec version was accepted";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("old.exr"), std::string::npos) << m;
    EXPECT_NE(m.find("codec version 2 is not supported"), std::string::npos) << m;
  }
  bytes[4] = 6;
  EXPECT_THROW(decode_isotropic_table(bytes, "new.exr"), Error);
}

// Payloads written by the codec-3 encoder (store format 1.2: smooth values, sigma following
// the values, and sigma units) and by the codec-4 encoder (store format 1.3: sigma following the
// values, without refined cells). They decode by the rules of their version, to within the
// precision the encoder reported, with the same cells invalid.
TEST(Codec, TablePayloadsOfEarlierCodecVersionsStillDecode) {
  const fs::path data = fs::path(GONIO_SOURCE_DIR) / "tests" / "store" / "data";
  struct Case {
    const char* file;
    IsotropicTable table;
    uint8_t version;
  };
  IsotropicTable units = test::glossy_table(4, 8, 16, 0.01, 5);
  for (auto& s : units.sigma)
    for (double& v : s)
      if (v > 0) v = 0.1;
  const Case cases[] = {{"codec3_smooth.bin", test::glossy_table(4, 8, 16), 3},
                        {"codec3_sigma_follows.bin", test::glossy_table(4, 8, 16, 0.01, 3), 3},
                        {"codec3_sigma_units.bin", units, 3},
                        {"codec4_sigma_follows.bin", test::glossy_table(4, 8, 16, 0.01, 3), 4}};
  for (const Case& c : cases) {
    SCOPED_TRACE(c.file);
    const auto bytes = test::read_bytes(data / c.file);
    ASSERT_GT(bytes.size(), 5u);
    ASSERT_EQ(bytes[4], c.version);
    const IsotropicTable back = decode_isotropic_table(bytes, c.file);
    const IsotropicTable& t = c.table;
    ASSERT_EQ(back.cells(), t.cells());
    ASSERT_EQ(back.sigma.empty(), t.sigma.empty());
    for (int ch = 0; ch < 3; ++ch)
      for (std::size_t i = 0; i < t.cells(); ++i) {
        const double a = t.values[ch][i], b = back.values[ch][i];
        ASSERT_EQ(cell_valid(a), cell_valid(b)) << "cell " << i;
        if (!cell_valid(a)) continue;
        if (t.sigma.empty()) {
          ASSERT_LE(std::abs(b - a), 1e-3 * a) << "cell " << i;
        } else {
          ASSERT_LE(std::abs(b - a), 0.125 * t.sigma[ch][i]) << "cell " << i;
          ASSERT_NEAR(back.sigma[ch][i], t.sigma[ch][i], t.sigma[ch][i] / 16) << "cell " << i;
        }
      }
  }
}

TEST(Codec, SamplePayloadsOfCodecVersionOneStillDecode) {
  SampleSet s(rgb_channels(), false);
  const double v[3] = {0.1, 0.2, 0.3};
  s.push_back({0.1, 0.2, 0.3, 0.4}, v, {});
  auto bytes = encode_samples(s, {});
  ASSERT_GT(bytes.size(), 5u);
  EXPECT_EQ(bytes[4], 3);       // table codec 4 left the sample layout as it was
  for (uint8_t old : {1, 2}) {  // same layout as version 3
    bytes[4] = old;
    const SampleSet b = decode_samples(bytes, "old.exr");
    ASSERT_EQ(b.size(), 1u);
    EXPECT_NEAR(b.value(2)[0], 0.3, 0.3 * kDefaultPrecision);
  }
  bytes[4] = 4;
  EXPECT_THROW(decode_samples(bytes, "new.exr"), Error);
}
