// A self-contained HTML page (inline CSS, SVG plots, PNG stills as data: URIs; no script, no
// external URL) from tables, plot panels and images: replay's report.html.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "monoalt/ui/plot.hpp"

namespace monoalt::ui {

struct ReportTable {
  std::string id;  ///< the section's HTML id, e.g. "summary"
  std::string title;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::string when_empty;  ///< shown instead of an empty table
};

struct ReportStill {
  std::string caption;
  std::vector<std::uint8_t> png;  ///< the bytes of a PNG file
  int width_px = 0, height_px = 0;
};

struct HtmlReport {
  std::string title;
  std::string subtitle;
  std::vector<ReportTable> tables;
  std::vector<PlotPanel> plots;
  std::string stills_note;  ///< what the stills' colours mean
  std::vector<ReportStill> stills;
};

/// RFC 4648 base64 with padding.
std::string base64(const std::vector<std::uint8_t>& bytes);

/// The page; every string of `report` is escaped. Same report, same bytes.
std::string renderHtmlReport(const HtmlReport& report);

}  // namespace monoalt::ui
