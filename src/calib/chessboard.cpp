// Chessboard views screened and fitted with OpenCV's calib3d.
#include "monoalt/calib/chessboard.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace monoalt::calib {

Chessboard parseBoard(const std::string& spec) {
  const std::string bad = "bad board '" + spec + "': expected chessboard:COLSxROWS:SQUARE_M (inner corners, e.g. "
                          "chessboard:9x6:0.025)";
  const std::string kind = "chessboard:";
  if (spec.rfind(kind, 0) != 0) throw BoardSpecError(bad);
  const std::string rest = spec.substr(kind.size());
  const auto x = rest.find('x');
  const auto colon = rest.find(':');
  if (x == std::string::npos || colon == std::string::npos || colon < x) throw BoardSpecError(bad);
  auto whole = [&](const std::string& s, int& out) {
    if (s.empty() || s.size() > 4 || s.find_first_not_of("0123456789") != std::string::npos) return false;
    out = std::stoi(s);
    return true;
  };
  Chessboard b;
  const std::string sq = rest.substr(colon + 1);
  char* end = nullptr;
  b.square_m = std::strtod(sq.c_str(), &end);
  if (!whole(rest.substr(0, x), b.cols) || !whole(rest.substr(x + 1, colon - x - 1), b.rows) || sq.empty() ||
      end != sq.c_str() + sq.size() || !(b.square_m > 0.0 && b.square_m < 10.0)) {
    throw BoardSpecError(bad);
  }
  if (b.cols < 3 || b.rows < 3) throw BoardSpecError("bad board '" + spec + "': at least 3x3 inner corners");
  return b;
}

const char* verdictName(Verdict v) {
  switch (v) {
    case Verdict::used: return "used";
    case Verdict::no_board: return "no board";
    case Verdict::blurred: return "blurred";
    case Verdict::too_small: return "too small";
    case Verdict::duplicate: return "duplicate";
  }
  return "?";
}

ViewCollector::ViewCollector(Chessboard board, ViewParams params, double row_scale, double row_offset)
    : board_(board), params_(params), row_scale_(row_scale), row_offset_(row_offset) {}

Verdict ViewCollector::add(const cv::Mat& grid, int frame_index) {
  auto verdict = [this](Verdict v) {
    ++counts_[static_cast<std::size_t>(v)];
    return v;
  };
  frame_size_ = {grid.cols, static_cast<int>(std::lround(grid.rows * row_scale_))};
  // A field is stretched back to the frame's shape (linear between its rows): square squares,
  // for which the detector and cornerSubPix's symmetric window are made.
  const cv::Mat* image = &grid;
  if (row_scale_ != 1.0) {
    cv::resize(grid, stretched_, frame_size_, 0, 0, cv::INTER_LINEAR);
    image = &stretched_;
  }
  const cv::Size pattern(board_.cols, board_.rows);
  std::vector<cv::Point2f> corners;
  const int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK;
  if (!cv::findChessboardCorners(*image, pattern, corners, flags)) return verdict(Verdict::no_board);
  // Sharpness before refinement: a blurred board's corners are found, but only roughly.
  const double edge_width_px = cv::estimateChessboardSharpness(*image, pattern, corners)[0];
  if (!(edge_width_px <= params_.max_edge_width_px)) return verdict(Verdict::blurred);
  cv::cornerSubPix(*image, corners, cv::Size(5, 5), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 50, 0.001));
  // Stretched row y is field row (y + 0.5) / s - 0.5 (cv::resize's pixel centres), frame row
  // s * that + offset.
  const double shift = row_offset_ + 0.5 * (1.0 - row_scale_);
  for (cv::Point2f& c : corners) c.y = static_cast<float>(c.y + shift);
  std::vector<cv::Point2f> hull;
  cv::convexHull(corners, hull);
  const double coverage = cv::contourArea(hull) / (static_cast<double>(frame_size_.width) * frame_size_.height);
  if (coverage < params_.min_coverage) return verdict(Verdict::too_small);
  for (const View& v : views_) {
    double sum = 0.0;
    for (std::size_t i = 0; i < corners.size(); ++i) sum += cv::norm(corners[i] - v.corners_px[i]);
    if (sum / static_cast<double>(corners.size()) < params_.min_move_px) return verdict(Verdict::duplicate);
  }
  views_.push_back({frame_index, std::move(corners), coverage, edge_width_px});
  return verdict(Verdict::used);
}

std::vector<View> spreadViews(const std::vector<View>& views, int max_views) {
  if (max_views <= 0 || static_cast<int>(views.size()) <= max_views) return views;
  std::vector<View> out;
  const double step = static_cast<double>(views.size()) / max_views;
  for (int i = 0; i < max_views; ++i) out.push_back(views[static_cast<std::size_t>(std::floor((i + 0.5) * step))]);
  return out;
}

namespace {

CalibrationResult fit(const std::vector<View>& views, const Chessboard& board, cv::Size frame_size, bool estimate_k3) {
  std::vector<cv::Point3f> object;
  for (int r = 0; r < board.rows; ++r) {
    for (int c = 0; c < board.cols; ++c) {
      object.emplace_back(static_cast<float>(c * board.square_m), static_cast<float>(r * board.square_m), 0.0f);
    }
  }
  std::vector<std::vector<cv::Point3f>> objects(views.size(), object);
  std::vector<std::vector<cv::Point2f>> images;
  for (const View& v : views) images.push_back(v.corners_px);
  cv::Mat k, d, std_in, std_ex, per_view;
  std::vector<cv::Mat> rvecs, tvecs;
  const int flags = estimate_k3 ? 0 : cv::CALIB_FIX_K3;
  CalibrationResult r;
  r.frame_size = frame_size;
  r.rms_px = cv::calibrateCamera(objects, images, frame_size, k, d, rvecs, tvecs, std_in, std_ex, per_view, flags,
                                 cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12));
  r.fx_px = k.at<double>(0, 0);
  r.fy_px = k.at<double>(1, 1);
  r.cx_px = k.at<double>(0, 2);
  r.cy_px = k.at<double>(1, 2);
  for (int i = 0; i < 5 && i < static_cast<int>(d.total()); ++i) r.dist[static_cast<std::size_t>(i)] = d.at<double>(i);
  for (std::size_t i = 0; i < views.size(); ++i) {
    r.frame_index.push_back(views[i].frame_index);
    r.view_rms_px.push_back(per_view.at<double>(static_cast<int>(i)));
  }
  return r;
}

}  // namespace

CalibrationResult calibrate(const std::vector<View>& views, const Chessboard& board, cv::Size frame_size,
                            bool estimate_k3) {
  auto tooFew = [](std::size_t n, const std::string& why) {
    std::ostringstream os;
    os << "only " << n << " usable chessboard view" << (n == 1 ? "" : "s") << why << ", at least " << kMinViews
       << " are needed";
    return CalibrationError(os.str());
  };
  if (views.size() < static_cast<std::size_t>(kMinViews)) throw tooFew(views.size(), "");
  CalibrationResult r = fit(views, board, frame_size, estimate_k3);
  std::vector<double> sorted = r.view_rms_px;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
  const double limit = std::max(0.5, 3.0 * sorted[sorted.size() / 2]);
  std::vector<View> kept;
  std::vector<int> outliers;
  for (std::size_t i = 0; i < views.size(); ++i) {
    if (r.view_rms_px[i] > limit) {
      outliers.push_back(views[i].frame_index);
    } else {
      kept.push_back(views[i]);
    }
  }
  if (outliers.empty()) return r;
  if (kept.size() < static_cast<std::size_t>(kMinViews)) throw tooFew(kept.size(), " after dropping outliers");
  r = fit(kept, board, frame_size, estimate_k3);
  r.outlier_frames = std::move(outliers);
  return r;
}

}  // namespace monoalt::calib
