// Plot and report tests: the SVG parses as XML with the expected slices, points and curves; the
// PNG comes out of Chromium; the report opens in headless Chromium with no script errors and
// all its images decoded.
#include <expat.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <regex>
#include <sstream>

#include "gonio/core/error.hpp"
#include "gonio/core/material.hpp"
#include "gonio/output/image.hpp"
#include "gonio/output/plot.hpp"
#include "gonio/output/report.hpp"

#include "../test_tools.hpp"
#include "output_test_util.hpp"

using namespace gonio;
using namespace gonio::output;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir() {
  return test::output_temp_dir("gonio_plot_tests");
}
using test::slurp;

MaterialDoc truth() {
  PhongModel m(PhongVariant::Classic, 3, true);
  m.ka = {0.005, 0.005, 0.005};
  m.kd = {0.5, 0.3, 0.2};
  m.ks = {0.4, 0.4, 0.4};
  m.ns = {30};
  return material_from_phong(m, rgb_channels());
}

// In-plane samples at theta_i = 0, 30, 60 (both sides), from the model with 2% sigma.
SampleSet inplane_data(const Brdf& b) {
  SampleSet s(rgb_channels(), true);
  std::vector<double> fr(3), sg(3);
  for (double ti : {0.0, 30.0, 60.0})
    for (double to = 0; to <= 80; to += 5)
      for (double po : {0.0, 180.0}) {
        const DirectionPair d{deg_to_rad(ti), 0.0, deg_to_rad(to), deg_to_rad(po)};
        b.eval(d.wi(), d.wo(), fr);
        for (int c = 0; c < 3; ++c)
          sg[static_cast<std::size_t>(c)] = 0.02 * fr[static_cast<std::size_t>(c)] + 1e-4;
        s.push_back(d, fr, sg);
      }
  return s;
}

// Counts elements by name with expat; fails the test on malformed XML.
std::map<std::string, int> element_counts(const std::string& xml) {
  std::map<std::string, int> counts;
  XML_Parser p = XML_ParserCreate("UTF-8");
  XML_SetUserData(p, &counts);
  XML_SetStartElementHandler(p, [](void* ud, const XML_Char* name, const XML_Char**) {
    ++(*static_cast<std::map<std::string, int>*>(ud))[name];
  });
  const bool ok = XML_Parse(p, xml.data(), static_cast<int>(xml.size()), 1) != XML_STATUS_ERROR;
  if (!ok)
    ADD_FAILURE() << "XML error: " << XML_ErrorString(XML_GetErrorCode(p)) << " at line "
                  << XML_GetCurrentLineNumber(p);
  XML_ParserFree(p);
  return counts;
}

}  // namespace

TEST(Plot, SvgHasSlicesPointsSigmaBarsAndCurves) {
  const auto fit = make_brdf(truth());
  const SampleSet data = inplane_data(*fit);
  PlotSummary sum;
  const std::string svg = plot_svg(data, fit.get(), {}, &sum);
  // The slice angles are found from the data.
  EXPECT_EQ(sum.incidence_deg, (std::vector<double>{0, 30, 60}));
  // 17 theta_o x 2 sides per slice (theta_o = 0 counted on both sides).
  for (std::size_t n : sum.points_per_slice) EXPECT_EQ(n, 34u);
  EXPECT_EQ(sum.curves, 9u);
  const auto counts = element_counts(svg);
  EXPECT_EQ(counts.at("svg"), 1);
  EXPECT_EQ(counts.at("polyline"), 9);
  EXPECT_EQ(counts.at("image"), 2);  // data and fit table images
  // Three circles per point (one per channel) plus the legend's.
  EXPECT_EQ(counts.at("circle"), 3 * 34 * 3 + 3);
  const std::regex sigma("class=\"sigma\"");
  EXPECT_EQ(
      std::distance(std::sregex_iterator(svg.begin(), svg.end(), sigma), std::sregex_iterator()),
      3 * 34 * 3);
  // Without a fit: no curves, one table image.
  const auto c2 = element_counts(plot_svg(data, nullptr));
  EXPECT_EQ(c2.count("polyline"), 0u);
  EXPECT_EQ(c2.at("image"), 1);
}

TEST(Plot, WritesSvgAndPngAndRejectsOtherTypes) {
  const auto dir = temp_dir();
  const auto fit = make_brdf(truth());
  const SampleSet data = inplane_data(*fit);
  write_plot(dir / "p.svg", data, fit.get());
  EXPECT_EQ(slurp(dir / "p.svg").rfind("<svg", 0), 0u);
  EXPECT_THROW(write_plot(dir / "p.pdf", data, fit.get()), InvalidOption);
  ASSERT_FALSE(chromium_path().empty()) << test::missing_tool_message("chromium");
  write_plot(dir / "p.png", data, fit.get());
  const std::string png = slurp(dir / "p.png");
  ASSERT_GT(png.size(), 1000u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
  // The IHDR width is the SVG's width (1200).
  const auto be32 = [&](std::size_t o) {
    return (static_cast<unsigned char>(png[o]) << 24) |
           (static_cast<unsigned char>(png[o + 1]) << 16) |
           (static_cast<unsigned char>(png[o + 2]) << 8) | static_cast<unsigned char>(png[o + 3]);
  };
  EXPECT_EQ(be32(16), 1200);
}

TEST(Report, OpensInHeadlessChromiumWithoutErrors) {
  ASSERT_FALSE(chromium_path().empty()) << test::missing_tool_message("chromium");
  const auto dir = temp_dir();
  const MaterialDoc doc = truth();
  ReportInputs in;
  in.data = inplane_data(*make_brdf(doc));
  in.data_name = "inplane.csv";
  in.fit = doc;
  in.fit->stddev = {{"ka", {1e-4, 1e-4, 1e-4}},
                    {"kd", {1e-3, 1e-3, 1e-3}},
                    {"ks", {2e-3, 2e-3, 2e-3}},
                    {"ns", 0.3}};
  FitInfo info;
  info.samples = in.data.size();
  info.converged = true;
  in.fit->fit = info;
  // A session directory with a JSON file.
  fs::create_directories(dir / "session");
  std::ofstream(dir / "session" / "session.json") << R"({"device": "sim", "points": 102})";
  in.session = session_facts(dir / "session");
  ReportOptions ro;
  ro.preview_size = 96;
  write_report(dir / "r.html", in, ro);
  const std::string html = slurp(dir / "r.html");
  // Self-contained: no external references.
  EXPECT_EQ(html.find("http://"), html.find("http://www.w3.org/2000/svg"));
  EXPECT_EQ(html.find("https://"), std::string::npos);
  EXPECT_EQ(html.find("src=\"file"), std::string::npos);
  EXPECT_NE(html.find("0.4 &#177; 0.002"), std::string::npos) << "fit table with uncertainties";
  EXPECT_NE(html.find("session.device"), std::string::npos);

  std::string out, err;
  // Offline: no host name resolves.
  const int rc =
      run_chromium({"--dump-dom", "--enable-logging=stderr", "--v=0",
                    "--host-resolver-rules=MAP * ~NOTFOUND", "file://" + (dir / "r.html").string()},
                   &out, &err);
  ASSERT_EQ(rc, 0) << err;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(out, m, std::regex("id=\"render-check\"[^>]*")));
  const std::string check = m[0];
  EXPECT_NE(check.find("data-errors=\"0\""), std::string::npos) << check;
  EXPECT_NE(check.find("data-broken-images=\"0\""), std::string::npos) << check;
  EXPECT_NE(check.find("data-images=\"4\""), std::string::npos) << check;
  EXPECT_NE(check.find("data-svgs=\"1\""), std::string::npos) << check;
  EXPECT_NE(check.find("data-external-requests=\"0\""), std::string::npos) << check;
  // No console errors from the page in Chromium's log.
  EXPECT_EQ(err.find("Uncaught"), std::string::npos) << err;
  EXPECT_EQ(
      err.find("CONSOLE(") != std::string::npos && err.find(":ERROR:CONSOLE") != std::string::npos,
      false)
      << err;

  // The check itself must be able to fail: a page with a script error.
  std::string bad = report_html(in, {96, false});
  bad.insert(bad.find("</body>"), "<script>undefined_function_call();</script>\n");
  std::ofstream(dir / "bad.html") << bad;
  std::string out2;
  run_chromium({"--dump-dom", "file://" + (dir / "bad.html").string()}, &out2, nullptr);
  ASSERT_TRUE(std::regex_search(out2, m, std::regex("id=\"render-check\"[^>]*")));
  EXPECT_NE(m[0].str().find("data-errors=\"1\""), std::string::npos) << m[0];

  // ... and so must the checks for console errors and for resources fetched from outside.
  std::string bad2 = report_html(in, {96, false});
  bad2.insert(bad2.find("</body>"),
              "<img src=\"http://gonio-report-test.invalid/x.png\" alt=\"\">\n"
              "<script>console.error('reported');</script>\n");
  std::ofstream(dir / "bad2.html") << bad2;
  std::string out3;
  run_chromium({"--dump-dom", "--host-resolver-rules=MAP * ~NOTFOUND",
                "file://" + (dir / "bad2.html").string()},
               &out3, nullptr);
  ASSERT_TRUE(std::regex_search(out3, m, std::regex("id=\"render-check\"[^>]*")));
  const std::string check2 = m[0];
  EXPECT_NE(check2.find("data-errors=\"2\""), std::string::npos) << check2;
  EXPECT_NE(check2.find("console.error: reported"), std::string::npos) << check2;
  EXPECT_NE(check2.find("failed to load http://gonio-report-test.invalid/x.png"), std::string::npos)
      << check2;
  EXPECT_NE(check2.find("data-external-requests=\"1\""), std::string::npos) << check2;
  EXPECT_NE(check2.find("data-broken-images=\"1\""), std::string::npos) << check2;
}
