// Internal: the skyline detector's feature grids (cell means of grey, blueness and texture) and cell table.
#pragma once

#include <opencv2/core.hpp>

#include "monoalt/vision/skyline.hpp"
#include "vision/skyline_geometry.hpp"

namespace monoalt::vision::skyline_detail {

/// Grey and blueness (B - R) averaged over fine (4-px) cells, their texture, the coarse (8-px)
/// grid of the three (log texture for the votes) and the interleaved fine features for sampling
/// along lines, all in `ws`.
void buildFeatureGrid(const cv::Mat& image, const Geometry& geo, SkylineWorkspace& ws);

/// Positions and radial weights of the coarse cells and the Hough's trigonometric tables, which
/// depend on the geometry only: computed when it changes, so a steady stream computes them once.
void prepareCoarseGeometry(const Geometry& geo, const Radial& radial, int max_deg, SkylineWorkspace& ws);

/// Coarse cells with their position relative to the centre and radial weight (zero-weight cells
/// left out), for the side statistics of many lines.
void buildCellTable(SkylineWorkspace& ws);

}  // namespace monoalt::vision::skyline_detail
