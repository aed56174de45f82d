// The reports (report.h) and their renderings (document.h): what the thesis report contains, that
// its claims and its Table 5.2 study measure what the simulation does, that the HTML and the PDF
// are well formed and deterministic, and the command line around them.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "cli_helpers.h"
#include "quadtrack/document.h"
#include "quadtrack/metrics.h"
#include "quadtrack/report.h"
#include "quadtrack/simulation.h"
#include "quadtrack/validation.h"
#include "scratch_dir.h"

using namespace quadtrack;
using quadtrack::testing_support::cli;
namespace fs = std::filesystem;

namespace {

ReportOptions quietOptions() {
  ReportOptions o;
  o.version = "test";
  o.commit = "abc";
  o.generated = "2026-01-01 00:00 UTC";
  o.timing = false;  // the only figures that differ run to run
  o.tuning = false;
  o.comparison = false;
  return o;
}

/// The thesis report without its swarm section, built once for the tests that read it.
const Report& thesis() {
  static const Report r = thesisReport(quietOptions());
  return r;
}

std::string readFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

const Claim* findClaim(const Report& r, const std::string& section, const std::string& words) {
  for (const Claim& c : r.claims)
    if (c.section == section && c.statement.find(words) != std::string::npos) return &c;
  return nullptr;
}

fs::path freshDir(const std::string& name) {
  // A path that does not exist yet, in a folder removed at exit (scratch_dir.h).
  return testing_support::scratchDir("qt-report-" + name) / "out";
}

}  // namespace

TEST(Document, NiceTicksAreRoundAndInsideTheRange) {
  const std::vector<double> t = doc::niceTicks(-0.37, 4.2, 5);
  ASSERT_GE(t.size(), 3u);
  for (const double v : t) {
    EXPECT_GE(v, -0.37);
    EXPECT_LE(v, 4.2);
  }
  EXPECT_DOUBLE_EQ(t[1] - t[0], 1.0);  // (4.57 / 5) rounds up to the step 1
  EXPECT_TRUE(doc::niceTicks(1, 1, 5).empty());
  EXPECT_TRUE(doc::niceTicks(0, std::nan(""), 5).empty());
}

TEST(Document, DecimationKeepsEachColumnsExtremesAndTheEnds) {
  std::vector<double> x, y;
  for (int i = 0; i <= 10000; ++i) {
    x.push_back(i * 1e-3);
    y.push_back(std::sin(i * 1e-2) + (i == 4321 ? 5.0 : 0.0));  // one spike
  }
  const std::vector<std::size_t> keep = doc::decimateMinMax(x, y, 100);
  EXPECT_LE(keep.size(), 2u * 100u + 2u);
  EXPECT_EQ(keep.front(), 0u);
  EXPECT_EQ(keep.back(), 10000u);
  EXPECT_NE(std::find(keep.begin(), keep.end(), 4321u), keep.end()) << "the spike survives";
  for (std::size_t i = 1; i < keep.size(); ++i)
    EXPECT_LT(keep[i - 1], keep[i]);  // time order
}

TEST(Document, NumbersAreShortAndLocaleFree) {
  EXPECT_EQ(doc::formatNumber(0.5), "0.5");
  EXPECT_EQ(doc::formatNumber(-3), "-3");
  EXPECT_EQ(doc::formatNumber(1234.5678, 4), "1235");
  EXPECT_EQ(doc::formatNumber(1.5e-5, 3), "1.5e-05");
  EXPECT_EQ(doc::formatNumber(0), "0");
}

TEST(ThesisReport, CaptionsEveryFigureOfChapter5) {
  // Figures 5.2 to 5.46 are the simulations of §5.1-§5.3 (5.1 is the Simulink diagram).
  const std::string html = doc::toHtml(thesis().document);
  for (int n = 2; n <= 46; ++n) {
    // "Figure 5.N" not followed by a digit (5.4 is not 5.40).
    const std::string fig = "Figure 5." + std::to_string(n);
    bool found = false;
    for (std::size_t at = html.find(fig); at != std::string::npos && !found;
         at = html.find(fig, at + 1))
      found = !std::isdigit(static_cast<unsigned char>(html[at + fig.size()]));
    EXPECT_TRUE(found) << fig;
  }
  EXPECT_NE(html.find("Table 5.2, Height"), std::string::npos);
  EXPECT_NE(html.find("Corrections and choices"), std::string::npos);
  EXPECT_NE(html.find("Provenance"), std::string::npos);
  // The exact JSON of each of the twelve thesis runs is embedded.
  for (const char* p : {"openloop-throttle", "pid-combined", "mpc-helix"})
    EXPECT_NE(html.find("Scenario " + std::string(p) + " (preset " + p + ")"), std::string::npos);
  EXPECT_NE(html.find("built from commit abc"), std::string::npos);
}

TEST(ThesisReport, ClaimsMeasureTheRuns) {
  const Report& r = thesis();
  ASSERT_GE(r.claims.size(), 40u);
  // Throttle: only z changes, exactly (tests/test_closed_loop.cpp: x, y and the angles stay 0.0).
  const Claim* only_z = findClaim(r, "5.1.1", "Only the height z changes");
  ASSERT_NE(only_z, nullptr);
  EXPECT_TRUE(only_z->pass);
  EXPECT_EQ(only_z->measured, "max 0");
  // Roll open loop: phi passes 1 rad within the 1 s flight, so the thrust's vertical part
  // (cos phi) no longer carries the weight and z falls: the thesis's "z remains unchanged" fails,
  // by decimetres, not by rounding.
  const Claim* roll_z = findClaim(r, "5.1.2", "height z remains unchanged");
  ASSERT_NE(roll_z, nullptr);
  EXPECT_FALSE(roll_z->pass);
  // Every claim of the MPC section holds (the closed-loop tests assert the same with tighter
  // tolerances: no overshoot < 0.1 %, tracking within 3 s).
  for (const Claim& c : r.claims) {
    if (c.section.rfind("5.3", 0) != 0) continue;
    EXPECT_TRUE(c.pass) << c.section << ": " << c.statement << " (" << c.measured << ")";
  }
  // A claim's table row carries its verdict.
  const std::string html = doc::toHtml(r.document);
  EXPECT_NE(html.find("<td class=\"fail\">FAIL</td>"), std::string::npos);
  EXPECT_NE(html.find("<td class=\"pass\">PASS</td>"), std::string::npos);
}

TEST(ThesisReport, Table52RowsAreTheRunsOfThoseGains) {
  // Row 7 of the height column is the pid-altitude preset itself (Table 5.2's last row): the
  // report's SSE equals the metric of that run.
  Simulation sim(*preset("pid-altitude"));
  sim.run();
  const Summary s = summarize(sim, 0);
  double sse = -1;
  for (const AxisMetrics& a : s.axes)
    if (a.axis == "z") sse = a.sse;
  ASSERT_GT(sse, 0);
  const std::string html = doc::toHtml(thesis().document);
  const std::size_t table = html.find("Table 5.2, Height");
  ASSERT_NE(table, std::string::npos);
  const std::size_t row7 = html.find("<tr><td class=\"num\">7</td>", table);
  ASSERT_NE(row7, std::string::npos);
  const std::string row = html.substr(row7, html.find("</tr>", row7) - row7);
  EXPECT_NE(row.find(">" + doc::formatNumber(sse) + "<"), std::string::npos) << row;
  EXPECT_NE(row.find(">232<"), std::string::npos) << "the printed SSE: " << row;
}

TEST(ThesisReport, IsDeterministicAndThePdfIsWellFormed) {
  const Report again = thesisReport(quietOptions());
  const std::string html = doc::toHtml(thesis().document);
  EXPECT_EQ(doc::toHtml(again.document), html);
  const std::string pdf = doc::toPdf(thesis().document);
  EXPECT_EQ(doc::toPdf(again.document), pdf);
  // PDF structure: header, every xref offset at its "N 0 obj", startxref at the table.
  ASSERT_EQ(pdf.rfind("%PDF-1.4\n", 0), 0u);
  const std::size_t sx = pdf.rfind("startxref\n");
  ASSERT_NE(sx, std::string::npos);
  const std::size_t xref = std::stoul(pdf.substr(sx + 10));
  ASSERT_EQ(pdf.compare(xref, 5, "xref\n"), 0);
  std::istringstream table(pdf.substr(xref + 5));
  int first = 0, count = 0;
  table >> first >> count;
  ASSERT_GT(count, 8);
  std::string off, gen, kind;
  table >> off >> gen >> kind;  // the free entry 0
  for (int i = 1; i < count; ++i) {
    table >> off >> gen >> kind;
    ASSERT_EQ(kind, "n");
    EXPECT_EQ(
        pdf.compare(std::stoul(off), std::to_string(i).size() + 6, std::to_string(i) + " 0 obj"), 0)
        << "object " << i;
  }
  // Pages: the tree's count equals the page objects, and every content stream's length is right.
  const std::size_t tree = pdf.find("/Type /Pages /Kids [");
  ASSERT_NE(tree, std::string::npos);
  const std::size_t count_at = pdf.find("] /Count ", tree);
  ASSERT_NE(count_at, std::string::npos);
  const std::size_t count_pages = std::stoul(pdf.substr(count_at + 9));
  std::size_t pages = 0, pos = 0;
  while ((pos = pdf.find("/Type /Page /Parent", pos)) != std::string::npos) {
    ++pages;
    ++pos;
  }
  EXPECT_EQ(pages, count_pages);
  EXPECT_GT(pages, 20u);
  pos = 0;
  while ((pos = pdf.find("<< /Length ", pos)) != std::string::npos) {
    const std::size_t len = std::stoul(pdf.substr(pos + 11));
    const std::size_t data = pdf.find("stream\n", pos) + 7;
    EXPECT_EQ(pdf.compare(data + len, 9, "endstream"), 0);
    pos = data;
  }
}

TEST(ThesisReport, TuningSectionRunsTheBundledSpecs) {
  ReportOptions o = quietOptions();
  o.tuning = true;
  o.tuning_swarm = 3;  // a small swarm: the section's machinery, not the study's result
  o.tuning_iterations = 1;
  const Report r = thesisReport(o);
  const std::string html = doc::toHtml(r.document);
  EXPECT_NE(html.find("Particle swarm tuning from the published values"), std::string::npos);
  for (const auto& [name, text] : bundledTuningSpecs())
    EXPECT_NE(html.find("<td>" + name + "</td>"), std::string::npos) << name;
  EXPECT_EQ(bundledTuningSpecs().size(), 7u);
  // Never worse than the start: particle 0 starts at the published values.
  EXPECT_EQ(html.find("<td class=\"num\">+"), std::string::npos);
  EXPECT_NE(html.find("reduced swarm (3 particles"), std::string::npos);
}

TEST(ThesisReport, ComparisonSectionHasEveryControllerReferenceAndPlant) {
  // The section's machinery on 2 s flights and a tiny learning spec (the full table is the
  // README's, from quadtrack_bench --comparison): 3 references x 2 plants x 7 controllers.
  ReportOptions o = quietOptions();
  o.comparison = true;
  o.comparison_options.duration_s = 2;
  o.comparison_options.learn.excitation_flights = 1;
  o.comparison_options.learn.flight_duration_s = 3;
  o.comparison_options.learn.max_epochs = 3;
  o.comparison_options.learn.stride_s = 0.05;
  const Report r = thesisReport(o);
  const std::string html = doc::toHtml(r.document);
  EXPECT_NE(html.find("E-SSPC, NMPC and NMPC + learned model"), std::string::npos);
  EXPECT_NE(html.find("shorter than the presets' 40 s"), std::string::npos);
  for (const char* c :
       {"<td>E-SSPC (thesis)</td>", "<td>NMPC + learned model</td>",
        "<td>NMPC + learned + observer</td>", "<td>E-SSPC + learned feed-forward</td>"}) {
    std::size_t n = 0;
    for (std::size_t p = html.find(c); p != std::string::npos; p = html.find(c, p + 1))
      ++n;
    EXPECT_EQ(n, 6u) << c;  // one per reference and plant
  }
  EXPECT_EQ(html.find("µs"), std::string::npos) << "no sample times without timing";
  EXPECT_EQ(r.runs, thesis().runs + 42 + 2 * 2);  // the rows and each model's two flights
}

TEST(ScenarioReport, HasTheRunsMetricsAnalysisAndParameters) {
  Scenario sc = *preset("mpc-circle");
  sc.duration_s = 5;
  const Report r = scenarioReport(sc, "mpc-circle", quietOptions());
  EXPECT_EQ(r.runs, 1);
  EXPECT_TRUE(r.claims.empty());
  const std::string html = doc::toHtml(r.document);
  for (const char* s :
       {"Metrics per axis", "E-SSPC closed loops at hover", "PID / PD loops at hover", "mpc.Q_xy",
        "Rotor speeds", "The flight in space"})
    EXPECT_NE(html.find(s), std::string::npos) << s;
  sc.vehicle.mass_kg = -1;
  EXPECT_THROW(scenarioReport(sc, "bad", quietOptions()), InputError);
}

TEST(ScenarioReport, KeepsBoundedRowsOfALongRunAndItsWholeMetrics) {
  // 300 s logged every 1 ms: 300001 rows, of which the report keeps every 16th (<= 20000, more
  // than a figure can show); the metrics are the whole run's (equal to a stored run's).
  Scenario sc = *preset("pid-yaw");
  sc.duration_s = 300;
  sc.log_interval_s = 1e-3;
  const Report r = scenarioReport(sc, "long", quietOptions());
  std::size_t longest = 0;
  for (const doc::Block& b : r.document.blocks)
    for (const doc::Plot& p : b.figure.panels)
      for (const doc::Series& s : p.series)
        longest = std::max(longest, s.x.size());
  EXPECT_GT(longest, 15000u);
  EXPECT_LE(longest, 20001u);
  Simulation stored(sc);
  stored.run();
  const Summary whole = summarize(stored, 0);
  double sse = -1;
  for (const AxisMetrics& a : whole.axes)
    if (a.axis == "psi") sse = a.sse;
  EXPECT_NE(doc::toHtml(r.document).find(">" + doc::formatNumber(sse) + "<"), std::string::npos);
}

TEST(ReportFiles, WrittenTogetherIntoAFolderThatIsCreated) {
  const fs::path dir = freshDir("write") / "nested";
  Scenario sc = *preset("pid-roll");
  sc.duration_s = 2;
  const Report r = scenarioReport(sc, "pid-roll", quietOptions());
  ASSERT_EQ(writeReport(r, dir.string()), "");
  EXPECT_EQ(readFile(dir / "report.html"), doc::toHtml(r.document));
  EXPECT_EQ(readFile(dir / "report.pdf"), doc::toPdf(r.document));
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    (void)e;
    ++files;
  }
  EXPECT_EQ(files, 2u) << "no temporary left behind";
  // A file where the folder should be is refused, and left as it is.
  const fs::path file = freshDir("file");
  std::ofstream(file) << "keep";
  EXPECT_NE(writeReport(r, file.string()), "");
  EXPECT_EQ(readFile(file), "keep");
}

TEST(ReportCli, RefusesWhatItWouldNotRead) {
  auto refused = [](const std::vector<std::string>& args, const std::string& words) {
    const auto r = cli(args);
    EXPECT_EQ(r.code, kExitBadInput) << r.err;
    EXPECT_NE(r.err.find(words), std::string::npos) << r.err;
  };
  refused({"--report", "thesis"}, "--out");
  refused({"--report", "thesis", "--out", "x", "--set", "mpc.hp=3"}, "--set");
  refused({"--report", "thesis", "--out", "x", "--report-tuning", "maybe"}, "must be on or off");
  refused({"--report", "mpc-circle", "--out", "x", "--report-tuning", "off"}, "--report thesis");
  refused({"--report", "thesis", "--out", "x", "--csv", "a.csv"}, "--csv");
  refused({"--report", "no-such-preset", "--out", freshDir("none").string()}, "no-such-preset");
  refused({"--headless", "--scenario", "mpc-circle", "--report-tuning", "off"}, "--report thesis");
}

TEST(ReportCli, ScenarioReportWithOverridesAndAReproducibleDate) {
  const fs::path a = freshDir("cli-a"), b = freshDir("cli-b");
  ::setenv("SOURCE_DATE_EPOCH", "1765000000", 1);
  const auto ra = cli({"--report", "pid-yaw", "--set", "duration=3", "--out", a.string()});
  const auto rb = cli({"--report", "pid-yaw", "--set", "duration=3", "--out", b.string()});
  ::setenv("SOURCE_DATE_EPOCH", "soon", 1);
  const auto bad = cli({"--report", "pid-yaw", "--out", b.string()});
  ::unsetenv("SOURCE_DATE_EPOCH");
  ASSERT_EQ(ra.code, kExitFinished) << ra.err;
  ASSERT_EQ(rb.code, kExitFinished) << rb.err;
  EXPECT_NE(ra.out.find("report.html"), std::string::npos);
  const std::string html = readFile(a / "report.html");
  EXPECT_EQ(html, readFile(b / "report.html")) << "byte-identical with SOURCE_DATE_EPOCH";
  EXPECT_EQ(readFile(a / "report.pdf"), readFile(b / "report.pdf"));
  EXPECT_NE(html.find("2025-12-06 05:46 UTC"), std::string::npos);  // date -u -d @1765000000
  EXPECT_NE(html.find("&quot;duration&quot;: 3.0"), std::string::npos)
      << "the --set is in the JSON";
  EXPECT_EQ(bad.code, kExitBadInput);
  EXPECT_NE(bad.err.find("SOURCE_DATE_EPOCH"), std::string::npos) << bad.err;
}
