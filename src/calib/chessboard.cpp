// Chessboard and ChArUco views screened and fitted with OpenCV's calib3d.
#include "monoalt/calib/chessboard.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace monoalt::calib {

namespace {

struct DictionaryName {
  const char* name;
  int id;
};
constexpr DictionaryName kDictionaries[] = {
    {"4x4_50", cv::aruco::DICT_4X4_50},   {"4x4_100", cv::aruco::DICT_4X4_100}, {"4x4_250", cv::aruco::DICT_4X4_250},
    {"5x5_50", cv::aruco::DICT_5X5_50},   {"5x5_100", cv::aruco::DICT_5X5_100}, {"5x5_250", cv::aruco::DICT_5X5_250},
    {"6x6_50", cv::aruco::DICT_6X6_50},   {"6x6_100", cv::aruco::DICT_6X6_100}, {"6x6_250", cv::aruco::DICT_6X6_250},
};

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::size_t from = 0;
  for (std::size_t at = s.find(sep); at != std::string::npos; at = s.find(sep, from)) {
    out.push_back(s.substr(from, at - from));
    from = at + 1;
  }
  out.push_back(s.substr(from));
  return out;
}

bool whole(const std::string& s, int& out) {
  if (s.empty() || s.size() > 4 || s.find_first_not_of("0123456789") != std::string::npos) return false;
  out = std::stoi(s);
  return true;
}

bool metres(const std::string& s, double& out) {
  char* end = nullptr;
  out = std::strtod(s.c_str(), &end);
  return !s.empty() && end == s.c_str() + s.size() && out > 0.0 && out < 10.0;
}

cv::Ptr<cv::aruco::CharucoBoard> charucoBoard(const Board& b) {
  return cv::aruco::CharucoBoard::create(b.cols, b.rows, static_cast<float>(b.square_m), static_cast<float>(b.marker_m),
                                         cv::aruco::getPredefinedDictionary(b.dictionary));
}

}  // namespace

Board parseBoard(const std::string& spec) {
  const std::string bad = "bad board '" + spec +
                          "': expected chessboard:COLSxROWS:SQUARE_M (inner corners, e.g. chessboard:9x6:0.025) or "
                          "charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT] (squares, e.g. charuco:8x6:0.04:0.03:4x4_50)";
  const std::vector<std::string> parts = split(spec, ':');
  Board b;
  if (parts[0] == "chessboard" && parts.size() == 3) {
    b.kind = Board::Kind::chessboard;
  } else if (parts[0] == "charuco" && (parts.size() == 4 || parts.size() == 5)) {
    b.kind = Board::Kind::charuco;
    if (!metres(parts[3], b.marker_m)) throw BoardSpecError(bad);
    b.dictionary_name = parts.size() == 5 ? parts[4] : "4x4_50";
    const auto* d = std::find_if(std::begin(kDictionaries), std::end(kDictionaries),
                                 [&](const DictionaryName& n) { return b.dictionary_name == n.name; });
    if (d == std::end(kDictionaries)) throw BoardSpecError("bad board '" + spec + "': unknown dictionary '" +
                                                           b.dictionary_name + "' (4x4_50, 5x5_100, 6x6_250...)");
    b.dictionary = d->id;
  } else {
    throw BoardSpecError(bad);
  }
  const std::vector<std::string> size = split(parts[1], 'x');
  if (size.size() != 2 || !whole(size[0], b.cols) || !whole(size[1], b.rows) || !metres(parts[2], b.square_m)) {
    throw BoardSpecError(bad);
  }
  if (b.cols < 3 || b.rows < 3) throw BoardSpecError("bad board '" + spec + "': at least 3x3");
  if (b.kind == Board::Kind::charuco && !(b.marker_m < b.square_m)) {
    throw BoardSpecError("bad board '" + spec + "': the marker must be smaller than the square");
  }
  return b;
}

std::vector<cv::Point3f> cornerPositions(const Board& board) {
  if (board.kind == Board::Kind::charuco) return charucoBoard(board)->chessboardCorners;
  std::vector<cv::Point3f> out;
  for (int r = 0; r < board.rows; ++r) {
    for (int c = 0; c < board.cols; ++c) {
      out.emplace_back(static_cast<float>(c * board.square_m), static_cast<float>(r * board.square_m), 0.0f);
    }
  }
  return out;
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

ViewCollector::ViewCollector(Board board, ViewParams params, double row_scale, double row_offset)
    : board_(std::move(board)), positions_(cornerPositions(board_)), params_(params), row_scale_(row_scale),
      row_offset_(row_offset) {}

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
  std::vector<cv::Point2f> corners;
  std::vector<int> ids;
  double edge_width_px = 0.0;
  if (board_.kind == Board::Kind::chessboard) {
    const cv::Size pattern(board_.cols, board_.rows);
    const int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK;
    if (!cv::findChessboardCorners(*image, pattern, corners, flags)) return verdict(Verdict::no_board);
    // Sharpness before refinement: a blurred board's corners are found, but only roughly.
    edge_width_px = cv::estimateChessboardSharpness(*image, pattern, corners)[0];
    if (!(edge_width_px <= params_.max_edge_width_px)) return verdict(Verdict::blurred);
    cv::cornerSubPix(*image, corners, cv::Size(5, 5), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 50, 0.001));
    for (int i = 0; i < static_cast<int>(corners.size()); ++i) ids.push_back(i);
  } else {
    if (!charuco_) charuco_ = charucoBoard(board_);
    std::vector<int> marker_ids;
    std::vector<std::vector<cv::Point2f>> markers;
    cv::aruco::detectMarkers(*image, charuco_->dictionary, markers, marker_ids);
    if (marker_ids.empty()) return verdict(Verdict::no_board);
    // The corners between the markers found, refined with cornerSubPix inside.
    cv::aruco::interpolateCornersCharuco(markers, marker_ids, *image, charuco_, corners, ids);
    const int least = std::max(6, static_cast<int>(std::ceil(params_.min_charuco_corners * static_cast<double>(positions_.size()))));
    if (static_cast<int>(corners.size()) < least) return verdict(Verdict::no_board);
    // A corner at the image's edge (a board partly out of view) has half a refinement window.
    std::size_t kept = 0;
    for (std::size_t i = 0; i < corners.size(); ++i) {
      const cv::Point2f c = corners[i];
      if (c.x < 8 || c.y < 8 || c.x > static_cast<float>(image->cols - 9) || c.y > static_cast<float>(image->rows - 9)) {
        continue;
      }
      corners[kept] = c;
      ids[kept++] = ids[i];
    }
    corners.resize(kept);
    ids.resize(kept);
    if (static_cast<int>(corners.size()) < least) return verdict(Verdict::no_board);
    // Refined again, in a window that stays between the corner and the markers around it (a
    // marker edge in the window pulls the corner): half the gap between them, in pixels from
    // the spacing of the corners found.
    double spacing_px = 1e9;
    for (std::size_t i = 0; i < corners.size(); ++i) {
      for (std::size_t j = i + 1; j < corners.size(); ++j) {
        if (std::abs(ids[i] - ids[j]) == 1 || std::abs(ids[i] - ids[j]) == board_.cols - 1) {
          spacing_px = std::min(spacing_px, static_cast<double>(cv::norm(corners[i] - corners[j])));
        }
      }
    }
    const double gap_px = spacing_px * 0.5 * (1.0 - board_.marker_m / board_.square_m);
    const int half = std::clamp(static_cast<int>(0.5 * gap_px), 2, 5);
    cv::cornerSubPix(*image, corners, cv::Size(half, half), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 50, 0.001));
    // No blur test: estimateChessboardSharpness's edge profiles cross the markers inside the
    // white squares (it rejects sharp views); a ChArUco board's corners are refined with
    // cornerSubPix inside interpolateCornersCharuco, and a blurred view shows in its error.
  }
  // Stretched row y is field row (y + 0.5) / s - 0.5 (cv::resize's pixel centres), frame row
  // s * that + offset.
  const double shift = row_offset_ + 0.5 * (1.0 - row_scale_);
  for (cv::Point2f& c : corners) c.y = static_cast<float>(c.y + shift);
  std::vector<cv::Point2f> hull;
  cv::convexHull(corners, hull);
  const double coverage = cv::contourArea(hull) / (static_cast<double>(frame_size_.width) * frame_size_.height);
  if (coverage < params_.min_coverage) return verdict(Verdict::too_small);
  // A repeat: most of its corners seen in an accepted view, where they were.
  std::vector<int> where(positions_.size(), -1);
  for (std::size_t i = 0; i < ids.size(); ++i) where[static_cast<std::size_t>(ids[i])] = static_cast<int>(i);
  for (const View& v : views_) {
    double sum = 0.0;
    int common = 0;
    for (std::size_t j = 0; j < v.ids.size(); ++j) {
      const int i = where[static_cast<std::size_t>(v.ids[j])];
      if (i < 0) continue;
      sum += cv::norm(corners[static_cast<std::size_t>(i)] - v.corners_px[j]);
      ++common;
    }
    if (2 * common >= static_cast<int>(corners.size()) && sum / common < params_.min_move_px) {
      return verdict(Verdict::duplicate);
    }
  }
  views_.push_back({frame_index, std::move(corners), std::move(ids), coverage, edge_width_px});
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

CalibrationResult fit(const std::vector<View>& views, const Board& board, cv::Size frame_size, bool estimate_k3) {
  const std::vector<cv::Point3f> positions = cornerPositions(board);
  std::vector<std::vector<cv::Point3f>> objects;
  std::vector<std::vector<cv::Point2f>> images;
  for (const View& v : views) {
    objects.emplace_back();
    for (const int id : v.ids) objects.back().push_back(positions[static_cast<std::size_t>(id)]);
    images.push_back(v.corners_px);
  }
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

CalibrationResult calibrate(const std::vector<View>& views, const Board& board, cv::Size frame_size,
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
