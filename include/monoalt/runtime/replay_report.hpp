// replay's report.html: the summary, the reasons pairs and frames were withheld, the plots and a
// few overlay stills on one self-contained page.
#pragma once

#include <string>
#include <vector>

#include "monoalt/altitude/estimator.hpp"
#include "monoalt/core/frame.hpp"
#include "monoalt/runtime/replay.hpp"
#include "monoalt/ui/html_report.hpp"
#include "monoalt/vision/motion_field.hpp"
#include "monoalt/vision/skyline.hpp"

namespace monoalt::runtime {

/// The summary's numbers as (quantity, value) rows: what formatSummary prints, as a table.
ui::ReportTable summaryTable(const ReplaySummary& s);

/// Why downward pairs had no altitude and forward frames no skyline: (camera, reason, count, share).
ui::ReportTable withheldTable(const ReplaySummary& s);

/// Whether frame `index` of a stream of `count` frames is one of the `stills` frames spread evenly
/// over the flight (never frame 0: the first downward frame has no pair).
bool isStillFrame(int index, std::size_t count, int stills);

/// A downward frame with its blocks and vectors drawn (figure 7 colours), captioned with its time
/// `t_s` from the start, its altitude (and `truth_m` when finite) or why it was withheld.
ui::ReportStill downwardStill(const core::Frame& frame, const altitude::AltitudeSample& sample,
                              const vision::MotionField& motion, int row_scale, double t_s, double truth_m);

/// A forward frame with its skyline drawn, captioned with its roll or why it has none.
ui::ReportStill forwardStill(const core::Frame& frame, const vision::SkylineResult& skyline,
                             cv::Point2d principal_point_px, double t_s);

/// Writes `path`; throws std::runtime_error naming it when it cannot.
void writeReplayReport(const std::string& path, const std::string& bundle_dir, const ReplaySummary& summary,
                       std::vector<ui::PlotPanel> plots, std::vector<ui::ReportStill> stills);

}  // namespace monoalt::runtime
