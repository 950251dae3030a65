// Camera calibration from views of a chessboard (SPEC section 6): the views a video offers are
// screened (board found, sharp, large enough, not a repeat), then OpenCV's calib3d fits the camera
// matrix and distortion. No I/O: `monoalt calibrate` reads the video and writes the result.
#pragma once

#include <array>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace cv::aruco {
class CharucoBoard;
}

namespace monoalt::calib {

/// A calibration target: a chessboard, whose size counts inner corners (where four squares
/// meet) as OpenCV's findChessboardCorners does, or a ChArUco board (OpenCV's aruco module),
/// whose size counts squares as cv::aruco::CharucoBoard does and which may be seen in part.
struct Board {
  enum class Kind { chessboard, charuco };
  Kind kind = Kind::chessboard;
  int cols = 9;
  int rows = 6;
  double square_m = 0.025;
  double marker_m = 0.0;  ///< charuco: marker side
  int dictionary = 0;     ///< charuco: cv::aruco::PREDEFINED_DICTIONARY_NAME
  std::string dictionary_name;
};

/// A board description that is not one parseBoard knows; what() is one line.
class BoardSpecError : public std::invalid_argument {
public:
  using std::invalid_argument::invalid_argument;
};

/// Parses "chessboard:COLSxROWS:SQUARE_M" (inner corners, square side in metres), e.g.
/// "chessboard:9x6:0.025", or "charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT]" (squares; DICT one of
/// 4x4_50 (default), 4x4_100, 4x4_250, 5x5_50, 5x5_100, 5x5_250, 6x6_50, 6x6_100, 6x6_250).
Board parseBoard(const std::string& spec);

/// Every inner corner of the board on its plane (z = 0), metres, indexed by corner id.
std::vector<cv::Point3f> cornerPositions(const Board& board);

struct ViewParams {
  /// A view whose corners' convex hull covers less than this fraction of the image says too
  /// little about the distortion, which is largest far from the centre.
  double min_coverage = 0.04;
  /// cv::estimateChessboardSharpness's edge rise distance above this (pixels of the image the
  /// board was found in): motion blur or focus, corners that cornerSubPix cannot place. Chessboards
  /// only: on a ChArUco board its edge profiles cross the markers.
  double max_edge_width_px = 4.0;
  /// A view whose corners lie within this (mean, frame pixels) of an accepted view's repeats it:
  /// a board held still adds weight to one pose, no information.
  double min_move_px = 12.0;
  int max_views = 40;  ///< more accepted views than this: a subset spread through the video
  /// ChArUco: fewer corners than this fraction of the board's (and than 6) is no view.
  double min_charuco_corners = 0.25;
};

enum class Verdict { used, no_board, blurred, too_small, duplicate };
const char* verdictName(Verdict v);  ///< "used", "no board", "blurred", "too small", "duplicate"

/// One accepted view: its corners in frame pixels (field rows mapped back to frame rows).
struct View {
  int frame_index = 0;
  std::vector<cv::Point2f> corners_px;
  std::vector<int> ids;        ///< corner ids (cornerPositions): all of a chessboard, some of a ChArUco board
  double coverage = 0.0;       ///< fraction of the image inside the corners' hull
  double edge_width_px = 0.0;  ///< sharpness (lower is sharper)
};

/// Screens views one image at a time. Images are grid images: a whole progressive frame, or one
/// field of an interlaced one (row_scale 2, row_offset 0 for the top field, 1 for the bottom).
/// A field is stretched to the frame's height, the corners found there and mapped to frame rows
/// (field row r is frame row 2 r + offset), so every result is in frame pixels, as the
/// pipeline's block centres are.
class ViewCollector {
public:
  ViewCollector(Board board, ViewParams params, double row_scale = 1.0, double row_offset = 0.0);
  /// `grid` is 8-bit grey; all images must have the same size.
  Verdict add(const cv::Mat& grid, int frame_index);
  [[nodiscard]] const std::vector<View>& views() const { return views_; }
  [[nodiscard]] int count(Verdict v) const { return counts_[static_cast<std::size_t>(v)]; }
  [[nodiscard]] cv::Size frameSize() const { return frame_size_; }

private:
  Board board_;
  std::vector<cv::Point3f> positions_;
  ViewParams params_;
  double row_scale_, row_offset_;
  cv::Size frame_size_;
  std::vector<View> views_;
  std::array<int, 5> counts_{};
  cv::Mat stretched_;
  cv::Ptr<cv::aruco::CharucoBoard> charuco_;
};

/// At most `max_views` of `views`, evenly spread through them (all when there are fewer).
std::vector<View> spreadViews(const std::vector<View>& views, int max_views);

struct CalibrationResult {
  cv::Size frame_size;
  double fx_px = 0.0, fy_px = 0.0, cx_px = 0.0, cy_px = 0.0;
  std::array<double, 5> dist{};  ///< k1, k2, p1, p2, k3
  double rms_px = 0.0;           ///< over every corner of every view kept
  std::vector<int> frame_index;  ///< of each view kept
  std::vector<double> view_rms_px;
  std::vector<int> outlier_frames;  ///< views dropped for a reprojection error far above the others'
};

/// Thrown when the views cannot calibrate the camera (too few); what() is one line.
class CalibrationError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

inline constexpr int kMinViews = 6;

/// cv::calibrateCamera on the views (k3 fixed at 0 unless `estimate_k3`: with a few dozen views
/// it mostly trades against k1 and k2). A view whose error is over 3 times the median and over
/// 0.5 px is dropped once and the fit repeated.
CalibrationResult calibrate(const std::vector<View>& views, const Board& board, cv::Size frame_size,
                            bool estimate_k3 = false);

}  // namespace monoalt::calib
