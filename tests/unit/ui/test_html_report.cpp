// The HTML report page: self-contained (no URL but data: ones), every string escaped, base64 right.
#include <gtest/gtest.h>

#include "monoalt/ui/html_report.hpp"

namespace monoalt::ui {
namespace {

std::vector<std::uint8_t> bytesOf(const std::string& s) { return {s.begin(), s.end()}; }

TEST(Base64, MatchesRfc4648TestVectors) {
  EXPECT_EQ(base64(bytesOf("")), "");
  EXPECT_EQ(base64(bytesOf("f")), "Zg==");
  EXPECT_EQ(base64(bytesOf("fo")), "Zm8=");
  EXPECT_EQ(base64(bytesOf("foo")), "Zm9v");
  EXPECT_EQ(base64(bytesOf("foob")), "Zm9vYg==");
  EXPECT_EQ(base64(bytesOf("fooba")), "Zm9vYmE=");
  EXPECT_EQ(base64(bytesOf("foobar")), "Zm9vYmFy");
  EXPECT_EQ(base64({0xff, 0xfe, 0x00}), "//4A");
}

HtmlReport sampleReport() {
  HtmlReport r;
  r.title = "monoalt replay: /flights/<today> & 'tomorrow'";
  r.subtitle = "sub";
  r.tables.push_back(
      {"summary", "Summary", {"quantity", "value"}, {{"valid altitude", "89 of 89 pairs"}, {"n", "12"}}, ""});
  r.tables.push_back({"withheld", "Withheld", {"camera", "reason", "count"}, {}, "None <at all>."});
  r.plots.push_back({"Altitude", "time (s)", "altitude (m)", {{"raw", {0, 1}, {30, 31}, {0, 0, 255}, false}}});
  r.stills_note = "green = direction";
  r.stills.push_back({"frame 3: \"withheld\" <no GPS>", {1, 2, 3}, 640, 480});
  return r;
}

TEST(HtmlReport, IsOneSelfContainedPage) {
  const std::string html = renderHtmlReport(sampleReport());
  EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_NE(html.find("</html>\n"), std::string::npos);
  EXPECT_EQ(html.find("://"), std::string::npos) << "no URL of anything outside the file";
  EXPECT_EQ(html.find("<script"), std::string::npos);
  EXPECT_NE(html.find("Content-Security-Policy"), std::string::npos);
  EXPECT_NE(html.find("<section id=\"summary\">"), std::string::npos);
  EXPECT_NE(html.find("<td class=\"num\">12</td>"), std::string::npos) << "numbers align right";
  EXPECT_NE(html.find("<td>89 of 89 pairs</td>"), std::string::npos) << "text aligns left";
  EXPECT_NE(html.find("<svg class=\"plot\""), std::string::npos);
  EXPECT_NE(html.find("src=\"data:image/png;base64,AQID\""), std::string::npos);
  EXPECT_NE(html.find("width=\"640\" height=\"480\""), std::string::npos);
  EXPECT_EQ(html, renderHtmlReport(sampleReport()));
}

TEST(HtmlReport, EscapesTitlesCellsAndCaptions) {
  const std::string html = renderHtmlReport(sampleReport());
  EXPECT_EQ(html.find("<today>"), std::string::npos);
  EXPECT_NE(html.find("<title>monoalt replay: /flights/&lt;today&gt; &amp; &#39;tomorrow&#39;</title>"),
            std::string::npos);
  EXPECT_NE(html.find("<p class=\"empty\">None &lt;at all&gt;.</p>"), std::string::npos);
  EXPECT_NE(html.find("alt=\"frame 3: &quot;withheld&quot; &lt;no GPS&gt;\""), std::string::npos);
  EXPECT_NE(html.find("<figcaption>frame 3: &quot;withheld&quot; &lt;no GPS&gt;</figcaption>"), std::string::npos);
}

}  // namespace
}  // namespace monoalt::ui
