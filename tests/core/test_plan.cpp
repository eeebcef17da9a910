// Scan plans: counts and geometry of each kind, determinism, options, plan files.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>

#include "gonio/core/error.hpp"
#include "gonio/core/plan.hpp"

namespace gonio {
namespace {

TEST(Plan, RandomIsDeterministicUniformAndInTheHemisphere) {
  const Plan a = make_plan("random:20000", 7);
  const Plan b = make_plan("random:20000,seed=7");
  const Plan c = make_plan("random:20000", 8);
  ASSERT_EQ(a.points.size(), 20000u);
  double mean_cos = 0, mean_cos2 = 0;
  for (std::size_t k = 0; k < a.points.size(); ++k) {
    const DirectionPair& d = a.points[k];
    EXPECT_EQ(d.theta_i, b.points[k].theta_i);
    EXPECT_EQ(d.phi_o, b.points[k].phi_o);
    ASSERT_GE(d.theta_i, 0);
    ASSERT_LE(d.theta_i, kPi / 2);
    ASSERT_LE(d.theta_o, kPi / 2);
    ASSERT_GE(d.phi_i, 0);
    ASSERT_LT(d.phi_i, 2 * kPi);
    mean_cos += std::cos(d.theta_o);
    mean_cos2 += std::cos(d.theta_o) * std::cos(d.theta_o);
  }
  EXPECT_NE(a.points[0].theta_i, c.points[0].theta_i);
  // Uniform in solid angle: cos(theta) ~ U(0,1), mean 1/2, mean square 1/3 (5 sigma bounds).
  mean_cos /= 20000;
  mean_cos2 /= 20000;
  EXPECT_NEAR(mean_cos, 0.5, 5 * 0.2887 / std::sqrt(20000.0));
  EXPECT_NEAR(mean_cos2, 1.0 / 3.0, 5 * 0.298 / std::sqrt(20000.0));
  // max_theta bounds theta.
  for (const auto& d : make_plan("random:500,max_theta=40").points) {
    EXPECT_LE(d.theta_i, deg_to_rad(40) + 1e-15);
    EXPECT_LE(d.theta_o, deg_to_rad(40) + 1e-15);
  }
}

TEST(Plan, GridCounts) {
  // 30 degree steps: theta 0, 30, 60 (90 is the horizon); phi 0..330 (12 values).
  // Directions: 1 (pole) + 2 * 12 = 25, pairs 625.
  EXPECT_EQ(make_plan("grid:30").points.size(), 625u);
  // isogrid: phi_i = 0, theta_i in {0, 30, 60}, outgoing 1 + 2 * 7 (phi 0..180) = 15.
  const Plan iso = make_plan("isogrid:30");
  EXPECT_EQ(iso.points.size(), 45u);
  for (const auto& d : iso.points) EXPECT_EQ(d.phi_i, 0.0);
  // inplane: 3 x 3, phi_o = phi_i + 180.
  const Plan in = make_plan("inplane:30");
  ASSERT_EQ(in.points.size(), 9u);
  for (const auto& d : in.points) EXPECT_NEAR(d.phi_o - d.phi_i, kPi, 1e-15);
  EXPECT_EQ(make_plan("inplane:10,max_theta=50").points.size(), 36u);
}

TEST(Plan, GridPointsAreDistinct) {
  const Plan g = make_plan("grid:20");
  std::set<std::tuple<double, double, double, double>> seen;
  for (const auto& d : g.points) seen.insert({d.theta_i, d.phi_i, d.theta_o, d.phi_o});
  EXPECT_EQ(seen.size(), g.points.size());
}

TEST(Plan, RusinkiewiczRecoversItsCoordinates) {
  const Plan r = make_plan("rusinkiewicz:6,5,4");
  ASSERT_FALSE(r.points.empty());
  const std::size_t skipped = r.extra["skipped"].get<std::size_t>();
  EXPECT_EQ(r.points.size() + skipped, 6u * 5u * 4u);
  EXPECT_GT(skipped, 0u);  // large theta_h + theta_d dips below the horizon
  for (const auto& d : r.points) {
    const HalfDiff hd = to_half_diff(d.wi(), d.wo());
    const double step_h = 90.0 / 6, step_d = 90.0 / 5;
    const double kh = rad_to_deg(hd.theta_h) / step_h - 0.5;
    const double kd = rad_to_deg(hd.theta_d) / step_d - 0.5;
    EXPECT_NEAR(kh, std::round(kh), 1e-9);
    EXPECT_NEAR(kd, std::round(kd), 1e-9);
  }
}

TEST(Plan, MalformedSpecsAreInvalidOptions) {
  for (const char* spec : {"random", "random:", "random:0", "random:-3", "random:abc", "grid:0",
                           "grid:x", "rusinkiewicz:3,3", "spiral:4", "grid:10,colour=red",
                           "grid:10,max_theta=95", "random:10,seed=x", "grid:10,,seed=1"})
    EXPECT_THROW(make_plan(spec), InvalidOption) << spec;
  try {
    (void)make_plan("spiral:4");
    FAIL();
  } catch (const InvalidOption& e) {
    EXPECT_EQ(e.field(), "plan_spec");
    EXPECT_EQ(std::string(e.what()),
              "plan_spec 'spiral:4': unknown kind 'spiral' (known: random, grid, isogrid, "
              "inplane, rusinkiewicz)");
  }
}

TEST(Plan, FileRoundTrip) {
  Plan p = make_plan("isogrid:15");
  p.extra["order"] = "serpentine";
  const auto path = std::filesystem::temp_directory_path() / "gonio_test_plan.json";
  write_plan(path, p);
  const Plan q = read_plan(path);
  EXPECT_EQ(q.spec, "isogrid:15");
  EXPECT_EQ(q.extra["order"], "serpentine");
  ASSERT_EQ(q.points.size(), p.points.size());
  for (std::size_t k = 0; k < p.points.size(); ++k) {
    // Grid angles are whole degrees and come back bit for bit.
    EXPECT_EQ(q.points[k].theta_i, p.points[k].theta_i);
    EXPECT_EQ(q.points[k].theta_o, p.points[k].theta_o);
    EXPECT_EQ(q.points[k].phi_o, p.points[k].phi_o);
  }
  EXPECT_EQ(load_plan(path.string()).points.size(), p.points.size());
  EXPECT_EQ(load_plan("inplane:30").points.size(), 9u);
  EXPECT_THROW(load_plan("no-such-plan.json"), InvalidOption);

  // Random plans survive to within a few ulp.
  const Plan r = make_plan("random:50", 3);
  write_plan(path, r);
  const Plan r2 = read_plan(path);
  for (std::size_t k = 0; k < r.points.size(); ++k)
    EXPECT_NEAR(r2.points[k].phi_o, r.points[k].phi_o, 1e-14);
  std::filesystem::remove(path);
}

// Every kind of the table makes its plan from its own grammar with small arguments.
TEST(Plan, EveryKindOfTheTableMakesAPlan) {
  ASSERT_EQ(plan_kinds().size(), 5u);
  for (const PlanKind& k : plan_kinds()) {
    std::string spec(k.grammar);
    for (const char* arg : {"NH", "ND", "NP", "STEP", "N"}) {
      for (auto at = spec.find(arg); at != std::string::npos; at = spec.find(arg))
        spec.replace(at, std::string_view(arg).size(),
                     std::string_view(arg) == "STEP" ? "30" : "3");
    }
    EXPECT_EQ(spec.rfind(std::string(k.name) + ":", 0), 0u) << spec;
    EXPECT_FALSE(make_plan(spec).points.empty()) << spec;
    EXPECT_EQ(find_plan_kind(k.name), &k);
    EXPECT_FALSE(k.description.empty());
  }
}

// A misspelt key of a plan file is an error naming it and the file; every key gonio writes
// reads back.
TEST(Plan, UnknownPlanFileKeysAreRefused) {
  const auto path = std::filesystem::temp_directory_path() / "gonio_test_plan_keys.json";
  Plan p = make_plan("inplane:30");
  for (std::string_view key : plan_extra_keys()) p.extra[std::string(key)] = 1;
  write_plan(path, p);
  EXPECT_EQ(read_plan(path).extra.size(), plan_extra_keys().size());
  nlohmann::json j = to_json(make_plan("inplane:30"));
  j["Spec"] = "inplane:30";
  std::ofstream(path) << j.dump();
  try {
    (void)read_plan(path);
    FAIL();
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path.string()), std::string::npos) << msg;
    EXPECT_NE(msg.find("unknown key 'Spec'"), std::string::npos) << msg;
  }
  p.extra["colour"] = "red";
  EXPECT_THROW(to_json(p), Error);
  std::filesystem::remove(path);
}

TEST(Plan, BadPlanFiles) {
  const auto path = std::filesystem::temp_directory_path() / "gonio_test_bad_plan.json";
  auto expect_bad = [&](const std::string& text, const char* fragment) {
    std::ofstream(path) << text;
    try {
      (void)read_plan(path);
      FAIL() << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos);
    }
  };
  expect_bad("[1,2]", "object");
  expect_bad(R"({"format":"gonio-plan","version":1,"points":[[1,2,3]]})", "points[0]");
  expect_bad(R"({"format":"gonio-plan","version":1,"points":[[1,2,95,0]]})", "theta");
  expect_bad(R"({"format":"gonio-plan","version":1,"points":[[1,"a",5,0]]})", "not a number");
  expect_bad(R"({"format":"other","version":1,"points":[]})", "not a gonio plan");
  expect_bad(R"({"format":"gonio-plan","version":9,"points":[]})", "version");
  expect_bad("{", "not valid JSON");
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace gonio
