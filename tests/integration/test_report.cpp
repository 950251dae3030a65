// replay's report.html in a real browser: a simulated flight replayed, the page loaded by headless
// Chromium (Debian's), no console message, and its DOM holds the plots, the tables and the stills.
#include <gtest/gtest.h>

#include <filesystem>
#include <regex>

#include <opencv2/imgcodecs.hpp>

#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::test {
namespace {

namespace fs = std::filesystem;

std::size_t countOf(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

std::vector<std::uint8_t> fromBase64(const std::string& text) {
  const std::string alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::vector<std::uint8_t> out;
  unsigned bits = 0;
  int count = 0;
  for (const char c : text) {
    const std::size_t v = alphabet.find(c);
    if (v == std::string::npos) break;  // '=' padding
    bits = (bits << 6) | static_cast<unsigned>(v);
    count += 6;
    if (count >= 8) {
      count -= 8;
      out.push_back(static_cast<std::uint8_t>((bits >> count) & 0xffU));
    }
  }
  return out;
}

/// The page as Chromium's DOM after load, and what it logged. Bounded in time, no display, runs
/// as root (no sandbox), its own profile so that parallel tests do not share one.
struct BrowserLoad {
  CommandResult run;
  std::vector<std::string> console;  ///< "...:CONSOLE..." lines: console.* calls, uncaught errors, CSP refusals
};

BrowserLoad loadInChromium(const std::string& html_path, const std::string& profile_dir) {
  BrowserLoad load;
  load.run = runCommand(
      "timeout 90 chromium --headless --no-sandbox --disable-gpu --no-first-run "
      "--user-data-dir='" +
      profile_dir + "' --enable-logging=stderr --v=0 --dump-dom 'file://" + fs::absolute(html_path).string() + "'");
  for (const std::string& line : splitLines(load.run.err)) {
    if (line.find(":CONSOLE") != std::string::npos) load.console.push_back(line);
  }
  return load;
}

bool haveChromium() { return runCommand("command -v chromium").exit_code == 0; }

/// A 2 s flight with a forward camera whose GPS log stops half-way: pairs withheld for the GPS.
std::string simulateHalfGpsFlight(const std::string& dir) {
  const std::string bundle = dir + "/flight";
  const CommandResult r = runMonoalt("simulate --quiet --texture '" + dataPath("textures/aerial_farm_road_nir_1.jpg") +
                                     "' --out '" + bundle + "' --seed 5 --duration 2 --horizon '" +
                                     dataPath("horizon/horizon_sea_island_1.jpg") + "' --roll-amplitude 4");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  const std::vector<std::string> lines = splitLines(readFile(bundle + "/gps.nmea"));
  std::string half;
  for (std::size_t i = 0; i < lines.size() / 2; ++i) half += lines[i] + "\r\n";
  writeFile(bundle + "/gps.nmea", half);
  return bundle;
}

TEST(Report, ChromiumLoadsItWithoutAConsoleErrorAndShowsPlotsTablesAndStills) {
  ASSERT_TRUE(haveChromium())
      << "chromium is not installed: scripts/install-deps.sh installs it (Debian package chromium)";
  const std::string dir = scratchDir("report");

  // The detector first: a page with a console error and an uncaught exception is caught.
  const std::string bad = writeFile(dir + "/bad.html",
                                    "<!DOCTYPE html><html><body><p>x</p><script>console.error('deliberate');"
                                    "notAFunction();</script></body></html>\n");
  const BrowserLoad bad_load = loadInChromium(bad, dir + "/profile");
  ASSERT_EQ(bad_load.run.exit_code, 0) << bad_load.run.err;
  ASSERT_EQ(bad_load.console.size(), 2u) << bad_load.run.err;
  EXPECT_NE(bad_load.console[1].find("Uncaught ReferenceError"), std::string::npos) << bad_load.console[1];

  const std::string bundle = simulateHalfGpsFlight(dir);
  const CommandResult replay = runMonoalt("replay --quiet '" + bundle + "' --out '" + dir + "/out'");
  ASSERT_EQ(replay.exit_code, 0) << replay.output;
  const std::string report = dir + "/out/report.html";
  ASSERT_TRUE(fs::exists(report));
  EXPECT_LT(fs::file_size(report), 2u << 20);
  EXPECT_EQ(readFile(report).find("://"), std::string::npos) << "a URL: the page must hold everything it shows";

  const BrowserLoad load = loadInChromium(report, dir + "/profile");
  ASSERT_EQ(load.run.exit_code, 0) << load.run.err;
  EXPECT_TRUE(load.console.empty()) << load.console.front();
  const std::string& dom = load.run.out;
  ASSERT_NE(dom.find("</html>"), std::string::npos) << "no DOM: " << load.run.err;

  // The plots: altitude with its truth, its error, roll, the two voltages; each with lines.
  EXPECT_EQ(countOf(dom, "<svg class=\"plot\""), 4u);
  for (const char* title :
       {"Height above ground", "Altitude error against the truth", "Roll from the forward", "Control outputs (AUTO)",
        ">truth<", ">pitch (Table 1)<", ">roll<", ">time (s)<", ">volts<", ">altitude (m)<", ">roll (deg)<"}) {
    EXPECT_NE(dom.find(title), std::string::npos) << title;
  }
  EXPECT_GE(countOf(dom, "<polyline"), 4u);
  // The summary as replay prints it, and why pairs were withheld: replay's own lines.
  EXPECT_NE(dom.find("<section id=\"summary\">"), std::string::npos);
  const std::regex valid_line("valid altitude +([0-9]+) of ([0-9]+) pairs");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(replay.out, m, valid_line)) << replay.out;
  EXPECT_NE(dom.find("<td>" + m[1].str() + " of " + m[2].str() + " pairs ("), std::string::npos) << replay.out;
  const std::regex withheld_line("no altitude +([0-9]+) pairs: ([^\n]+)");
  ASSERT_TRUE(std::regex_search(replay.out, m, withheld_line)) << "the GPS cut withheld nothing: " << replay.out;
  EXPECT_NE(dom.find("<section id=\"withheld\">"), std::string::npos);
  EXPECT_NE(dom.find("<td>" + m[2].str() + "</td><td class=\"num\">" + m[1].str() + "</td>"), std::string::npos)
      << m[2].str();

  // Stills: three spread downward frames, the first withheld pair, one forward frame; real PNGs.
  EXPECT_EQ(countOf(dom, "<figure class=\"still\">"), 5u);
  EXPECT_NE(dom.find("withheld: "), std::string::npos);
  EXPECT_NE(dom.find("Forward frame "), std::string::npos);
  // (Found by hand: std::regex recurses per character, and an image is half a megabyte.)
  const std::string prefix = "data:image/png;base64,";
  int decoded = 0;
  for (std::size_t at = dom.find(prefix); at != std::string::npos; at = dom.find(prefix, at + 1)) {
    const std::size_t begin = at + prefix.size();
    const cv::Mat still = cv::imdecode(fromBase64(dom.substr(begin, dom.find('"', begin) - begin)), cv::IMREAD_COLOR);
    EXPECT_EQ(still.size(), cv::Size(480, 360)) << "still " << decoded;
    ++decoded;
  }
  EXPECT_EQ(decoded, 5);

  // Same replay, same page, byte for byte.
  ASSERT_EQ(runMonoalt("replay --quiet '" + bundle + "' --out '" + dir + "/again'").exit_code, 0);
  EXPECT_EQ(readFile(report), readFile(dir + "/again/report.html"));
  // --no-report leaves it out, the CSVs still come.
  ASSERT_EQ(runMonoalt("replay --quiet --no-report '" + bundle + "' --out '" + dir + "/none'").exit_code, 0);
  EXPECT_FALSE(fs::exists(dir + "/none/report.html"));
  EXPECT_TRUE(fs::exists(dir + "/none/altitude.csv"));
}

}  // namespace
}  // namespace monoalt::test
