// The HTML report page: a header, the tables, the SVG plots, the stills, one inline style sheet.
#include "monoalt/ui/html_report.hpp"

#include "monoalt/ui/svg_plot.hpp"

namespace monoalt::ui {
namespace {

// A policy that lets the page load nothing but itself: a stray external URL would show up as a
// console error in a browser (the integration test looks for any).
constexpr const char* kHead = R"(<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; img-src data:; style-src 'unsafe-inline'">
<meta name="viewport" content="width=device-width, initial-scale=1">
)";

constexpr const char* kStyle = R"(<style>
body { font: 15px/1.45 system-ui, -apple-system, "Segoe UI", "DejaVu Sans", sans-serif; color: #1d2330;
  background: #f4f5f7; margin: 0; }
main { max-width: 1000px; margin: 0 auto; padding: 20px 20px 48px; }
h1 { font-size: 26px; margin: 8px 0 2px; }
h2 { font-size: 19px; margin: 30px 0 10px; border-bottom: 1px solid #d5d8de; padding-bottom: 4px; }
.subtitle { color: #5b6270; margin: 0 0 8px; }
table { border-collapse: collapse; background: #fff; box-shadow: 0 1px 2px rgba(0,0,0,.08); }
th, td { padding: 5px 14px; border-bottom: 1px solid #e6e8ec; text-align: left; }
th { background: #eceef2; font-weight: 600; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.empty { color: #2f7d32; }
figure { margin: 0 0 16px; background: #fff; box-shadow: 0 1px 2px rgba(0,0,0,.08); padding: 8px; }
figcaption { color: #3a4150; font-size: 14px; padding: 4px 2px 0; }
svg.plot { display: block; max-width: 100%; height: auto; font-size: 12px; }
svg .title { font-size: 15px; font-weight: 600; fill: #1d2330; }
svg .label { font-size: 13px; fill: #3a4150; }
svg .tick { fill: #3a4150; }
svg .nodata { font-size: 16px; fill: #b03030; }
svg .grid { stroke: #e4e6ea; stroke-width: 1; }
svg .frame { fill: none; stroke: #6b7280; stroke-width: 1; }
svg .series { fill: none; stroke-width: 2; stroke-linejoin: round; stroke-linecap: round; }
svg .dots { fill: none; stroke-width: 4.5; stroke-linecap: round; }
svg .key { stroke-width: 3; }
svg .legend rect { fill: #fff; fill-opacity: .88; stroke: #c9cdd4; }
.stills { display: grid; grid-template-columns: repeat(auto-fill, minmax(460px, 1fr)); gap: 14px; }
.stills img { display: block; width: 100%; height: auto; image-rendering: auto; }
.note { color: #3a4150; }
</style>
</head>
)";

/// A number, possibly signed and with a percent sign ("12", "-0.5", "2.2 %").
bool isNumber(const std::string& value) {
  if (value.empty() || value.find_first_of("0123456789") == std::string::npos) return false;
  return value.find_first_not_of("0123456789.+- %") == std::string::npos;
}

std::string cell(const std::string& tag, const std::string& value) {
  // Numbers align right, as in a spreadsheet; text left.
  const bool numeric = isNumber(value);
  return "<" + tag + (numeric && tag == "td" ? " class=\"num\"" : "") + ">" + escapeHtml(value) + "</" + tag + ">";
}

std::string table(const ReportTable& t) {
  std::string out = "<section id=\"" + escapeHtml(t.id) + "\">\n<h2>" + escapeHtml(t.title) + "</h2>\n";
  if (t.rows.empty()) return out + "<p class=\"empty\">" + escapeHtml(t.when_empty) + "</p>\n</section>\n";
  out += "<table>\n<thead><tr>";
  for (const std::string& h : t.header) out += cell("th", h);
  out += "</tr></thead>\n<tbody>\n";
  for (const auto& row : t.rows) {
    out += "<tr>";
    for (const std::string& v : row) out += cell("td", v);
    out += "</tr>\n";
  }
  return out + "</tbody>\n</table>\n</section>\n";
}

std::string plots(const std::vector<PlotPanel>& panels) {
  std::string out = "<section id=\"plots\">\n<h2>Plots</h2>\n";
  for (const PlotPanel& p : panels) out += "<figure>" + renderSvgPlot(p) + "</figure>\n";
  return out + "</section>\n";
}

std::string stills(const HtmlReport& r) {
  std::string out = "<section id=\"stills\">\n<h2>Overlay stills</h2>\n<p class=\"note\">" + escapeHtml(r.stills_note) +
                    "</p>\n<div class=\"stills\">\n";
  for (const ReportStill& s : r.stills) {
    out += "<figure class=\"still\"><img alt=\"" + escapeHtml(s.caption) + "\" width=\"" + std::to_string(s.width_px) +
           "\" height=\"" + std::to_string(s.height_px) + "\" src=\"data:image/png;base64," + base64(s.png) +
           "\"><figcaption>" + escapeHtml(s.caption) + "</figcaption></figure>\n";
  }
  return out + "</div>\n</section>\n";
}

}  // namespace

std::string base64(const std::vector<std::uint8_t>& bytes) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = (unsigned{bytes[i]} << 16) | (unsigned{bytes[i + 1]} << 8) | bytes[i + 2];
    for (int shift : {18, 12, 6, 0}) out += kAlphabet[(v >> shift) & 63];
  }
  const std::size_t rest = bytes.size() - i;
  if (rest > 0) {
    const unsigned v = (unsigned{bytes[i]} << 16) | (rest == 2 ? unsigned{bytes[i + 1]} << 8 : 0U);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += rest == 2 ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string renderHtmlReport(const HtmlReport& r) {
  std::string out = kHead;
  out += "<title>" + escapeHtml(r.title) + "</title>\n";
  out += kStyle;
  out += "<body>\n<main>\n<h1>" + escapeHtml(r.title) + "</h1>\n<p class=\"subtitle\">" + escapeHtml(r.subtitle) +
         "</p>\n";
  for (const ReportTable& t : r.tables) out += table(t);
  out += plots(r.plots);
  if (!r.stills.empty()) out += stills(r);
  return out + "</main>\n</body>\n</html>\n";
}

}  // namespace monoalt::ui
