// `monoalt calibrate` on chessboard videos rendered through a known lens: it recovers the camera
// matrix and the distortion, rejects the views it should, and refuses bad input in one line.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <regex>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "monoalt/altitude/calibration_table.hpp"
#include "monoalt/capture/media_writer.hpp"
#include "monoalt/runtime/settings.hpp"
#include "monoalt/sim/flight.hpp"
#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::test {
namespace {

// The lens of the synthetic camera (OpenCV's model), frame pixels.
constexpr double kFx = 780.0, kFy = 780.0, kCx = 322.5, kCy = 236.0;
constexpr double kK1 = -0.25, kK2 = 0.08, kP1 = 0.0006, kP2 = -0.0004;
constexpr int kW = 640, kH = 480;
constexpr int kCols = 9, kRows = 6;  // inner corners
constexpr double kSquare_m = 0.03;
constexpr int kSuper = 4;  // samples per pixel side
constexpr double kOpticsBlur_px = 1.0;
constexpr int kTexturePx = 60;  // a drawn board's square, texture pixels

cv::Mat cameraMatrix() { return (cv::Mat_<double>(3, 3) << kFx, 0, kCx, 0, kFy, kCy, 0, 0, 1); }
cv::Mat distCoeffs() { return (cv::Mat_<double>(1, 5) << kK1, kK2, kP1, kP2, 0.0); }

/// Renders chessboard views through the lens: each sample of the image is traced back (the lens
/// undone with cv::undistortPoints, to convergence) onto the board's plane, kSuper^2 samples a pixel.
class BoardRenderer {
public:
  BoardRenderer() {
    std::vector<cv::Point2d> samples;
    for (int r = 0; r < kH * kSuper; ++r) {
      for (int c = 0; c < kW * kSuper; ++c) {
        samples.emplace_back((c + 0.5) / kSuper - 0.5, (r + 0.5) / kSuper - 0.5);
      }
    }
    cv::undistortPoints(samples, rays_, cameraMatrix(), distCoeffs(), cv::noArray(), cv::noArray(),
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-14));
  }

  /// The board at rotation `rvec` (radians) with its centre on the ray of pixel `centre` at depth z_m.
  /// Empty when part of the board or its white margin would leave the image.
  [[nodiscard]] cv::Mat render(cv::Vec3d rvec, cv::Point2d centre, double z_m) const {
    return render(rvec, centre, z_m, cv::Mat());
  }

  /// The same for a board drawn in `texture` (kTexturePx a square, origin its top-left corner)
  /// instead of the kCols x kRows chessboard.
  /// `whole`: empty unless the board and its margin are all in view (a ChArUco board need not be).
  [[nodiscard]] cv::Mat render(cv::Vec3d rvec, cv::Point2d centre, double z_m, const cv::Mat& texture,
                               bool whole = true) const {
    // Board extent in squares, from the first inner corner (chessboard) or the board's corner.
    const bool textured = !texture.empty();
    const double x0 = textured ? 0.0 : -1.0, y0 = x0;
    const double x1 = textured ? static_cast<double>(texture.cols) / kTexturePx : kCols;
    const double y1 = textured ? static_cast<double>(texture.rows) / kTexturePx : kRows;
    cv::Matx33d rot;
    cv::Rodrigues(rvec, rot);
    const cv::Vec3d mid((x0 + x1) * kSquare_m / 2, (y0 + y1) * kSquare_m / 2, 0.0);
    const cv::Vec3d ray((centre.x - kCx) / kFx, (centre.y - kCy) / kFy, 1.0);
    const cv::Vec3d t = z_m * ray - rot * mid;
    // The board with its margin must be in view (projected through the true lens).
    std::vector<cv::Point3d> outline;
    for (double x : {x0 - 1.0, x1 + 1.0}) {
      for (double y : {y0 - 1.0, y1 + 1.0}) outline.emplace_back(x * kSquare_m, y * kSquare_m, 0.0);
    }
    std::vector<cv::Point2d> seen;
    cv::projectPoints(outline, rvec, t, cameraMatrix(), distCoeffs(), seen);
    for (const auto& p : seen) {
      if (whole && (p.x < 4 || p.y < 4 || p.x > kW - 5 || p.y > kH - 5)) return {};
    }
    // Normalised image point (x, y, 1) ~ [r1 r2 t] (X, Y, 1): invert that homography.
    const cv::Matx33d h(rot(0, 0), rot(0, 1), t[0], rot(1, 0), rot(1, 1), t[1], rot(2, 0), rot(2, 1), t[2]);
    const cv::Matx33d inv = h.inv();
    cv::Mat fine(kH * kSuper, kW * kSuper, CV_8UC1);
    for (int r = 0; r < fine.rows; ++r) {
      auto* row = fine.ptr<std::uint8_t>(r);
      for (int c = 0; c < fine.cols; ++c) {
        const cv::Point2d& n = rays_[static_cast<std::size_t>(r) * fine.cols + c];
        const cv::Vec3d b = inv * cv::Vec3d(n.x, n.y, 1.0);
        const double x = b[0] / b[2] / kSquare_m, y = b[1] / b[2] / kSquare_m;
        std::uint8_t v = 110;  // the room behind the board
        if (x >= x0 - 1 && x < x1 + 1 && y >= y0 - 1 && y < y1 + 1) v = 230;  // white margin
        if (x >= x0 && x < x1 && y >= y0 && y < y1) {
          if (textured) {
            const int tx = std::min(texture.cols - 1, static_cast<int>(x * kTexturePx));
            const int ty = std::min(texture.rows - 1, static_cast<int>(y * kTexturePx));
            v = texture.at<std::uint8_t>(ty, tx) > 127 ? 230 : 25;
          } else {
            const int ix = static_cast<int>(std::floor(x)), iy = static_cast<int>(std::floor(y));
            v = ((ix + iy) & 1) == 0 ? 25 : 230;
          }
        }
        row[c] = v;
      }
    }
    cv::Mat image;
    cv::resize(fine, image, cv::Size(kW, kH), 0, 0, cv::INTER_AREA);
    // The optics of a small analogue camera: without any blur, a field (every other row) of a
    // board edge is aliased as no camera's is.
    cv::GaussianBlur(image, image, cv::Size(), kOpticsBlur_px);
    return image;
  }

private:
  std::vector<cv::Point2d> rays_;
};

struct Video {
  std::string path;
  int poses = 0;
};

/// The error is one line on stderr, "monoalt: error: ..." containing `what`; exit `exit_code`.
void expectOneLineError(const CommandResult& r, const std::string& what, int exit_code) {
  EXPECT_EQ(r.exit_code, exit_code) << r.output;
  int errors = 0;
  for (const std::string& line : splitLines(r.err)) {
    if (line.find("error") == std::string::npos) continue;
    ++errors;
    EXPECT_EQ(line.rfind("monoalt: error: ", 0), 0U) << line;
    EXPECT_NE(line.find(what), std::string::npos) << line;
  }
  EXPECT_EQ(errors, 1) << r.err;
}

/// A calibration video as a person records one: the board held at many poses over the image
/// (each for three frames), a few frames without it, one pose blurred, one far away.
Video renderVideo(const std::string& dir) {
  const BoardRenderer renderer;
  Video v{dir + "/board.mkv", 0};
  capture::VideoFileWriter writer(v.path, capture::VideoCodec::ffv1, 29.97, cv::Size(kW, kH), false);
  const cv::Mat empty(kH, kW, CV_8UC1, cv::Scalar(110));
  for (int i = 0; i < 3; ++i) writer.write(empty);
  const double d = M_PI / 180.0;
  int k = 0;
  for (const double cy : {130.0, 240.0, 350.0}) {
    for (const double cx : {170.0, 320.0, 470.0}) {
      for (const double tilt : {-1.0, 1.0}) {
        // Tilts alternate in direction so that focal length and depth are told apart.
        const cv::Vec3d rvec(tilt * 28 * d * ((k % 3) - 1 + 0.5), tilt * 25 * d * (((k / 3) % 2) ? 1 : -1), 8 * d * tilt);
        ++k;
        cv::Mat image = renderer.render(rvec, {cx, cy}, 0.62);
        for (double z = 0.58; image.empty() && z < 1.0; z += 0.04) image = renderer.render(rvec, {cx, cy}, z);
        if (image.empty()) continue;
        ++v.poses;
        for (int i = 0; i < 3; ++i) writer.write(image);
      }
    }
  }
  cv::Mat blurred;
  cv::GaussianBlur(renderer.render({0.1, -0.2, 0.0}, {320, 240}, 0.7), blurred, cv::Size(), 3.5);
  writer.write(blurred);
  writer.write(renderer.render({0.0, 0.2, 0.1}, {320, 240}, 1.6));  // too small
  for (int i = 0; i < 3; ++i) writer.write(empty);
  writer.finish();
  return v;
}

/// A ChArUco board (8x6 squares of 30 mm, markers of 22 mm, DICT_4X4_50) at the same poses, once
/// each, but nearer: where it leaves the image (most of the poses), only its corners in view count.
Video renderCharucoVideo(const std::string& dir) {
  const BoardRenderer renderer;
  const auto board = cv::aruco::CharucoBoard::create(8, 6, 0.03f, 0.022f,
                                                     cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50));
  cv::Mat texture;
  board->draw(cv::Size(8 * kTexturePx, 6 * kTexturePx), texture, 0, 1);
  Video v{dir + "/charuco.mkv", 0};
  capture::VideoFileWriter writer(v.path, capture::VideoCodec::ffv1, 29.97, cv::Size(kW, kH), false);
  const double d = M_PI / 180.0;
  int k = 0;
  for (const double cy : {130.0, 240.0, 350.0}) {
    for (const double cx : {170.0, 320.0, 470.0}) {
      for (const double tilt : {-1.0, 1.0}) {
        const cv::Vec3d rvec(tilt * 28 * d * ((k % 3) - 1 + 0.5), tilt * 25 * d * (((k / 3) % 2) ? 1 : -1), 8 * d * tilt);
        ++k;
        writer.write(renderer.render(rvec, {cx, cy}, 0.45, texture, false));
        ++v.poses;
      }
    }
  }
  writer.finish();
  return v;
}

class Calibrate : public ::testing::Test {
protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(scratchDir("calibrate"));
    video_ = new Video(renderVideo(*dir_));
    std::ofstream(*dir_ + "/progressive.yaml") << "down:\n  interlaced: false\n";
  }
  static void TearDownTestSuite() {
    delete video_;
    delete dir_;
  }
  static runtime::Settings loadFragment(const std::string& path) {
    runtime::SettingsLoader loader;
    loader.addFile(path);
    runtime::Settings s = loader.load();
    EXPECT_TRUE(loader.warnings().empty()) << loader.warnings().front();
    return s;
  }
  static double rmsOf(const std::string& err) {
    std::smatch m;
    const std::regex re("RMS reprojection error ([0-9.]+) px");
    return std::regex_search(err, m, re) ? std::stod(m[1]) : -1.0;
  }
  static int countOf(const std::string& err, const std::string& what) {
    std::smatch m;
    const std::regex re("([0-9]+) " + what);
    return std::regex_search(err, m, re) ? std::stoi(m[1]) : -1;
  }
  static void expectLens(const runtime::Settings& s, double k_tol_1, double k_tol_2) {
    const std::vector<double>& k = s.down_lens.camera_matrix;
    ASSERT_EQ(k.size(), 9U);
    EXPECT_NEAR(k[0], kFx, 0.01 * kFx);
    EXPECT_NEAR(k[4], kFy, 0.01 * kFy);
    EXPECT_NEAR(k[2], kCx, 0.01 * kCx);
    EXPECT_NEAR(k[5], kCy, 0.01 * kCy);
    EXPECT_NEAR(s.down.focal_length_px, 0.5 * (k[0] + k[4]), 1e-3);
    EXPECT_NEAR(s.down.principal_point_px.x, k[2], 1e-3);
    ASSERT_EQ(s.down_lens.dist_coeffs.size(), 5U);
    EXPECT_NEAR(s.down_lens.dist_coeffs[0], kK1, k_tol_1);
    EXPECT_NEAR(s.down_lens.dist_coeffs[1], kK2, k_tol_2);
    EXPECT_NEAR(s.down_lens.dist_coeffs[2], kP1, 5e-4);
    EXPECT_NEAR(s.down_lens.dist_coeffs[3], kP2, 5e-4);
    EXPECT_EQ(s.down_lens.dist_coeffs[4], 0.0);
    // The point of it all: undistorting with the fitted lens puts every point of the image where
    // the true lens does (up to a common shift, a principal point the pose absorbs). The lens
    // moves the corners of this image by 24 px.
    std::vector<cv::Point2d> grid, truth, fitted;
    for (int y = 0; y < kH; y += 40) {
      for (int x = 0; x < kW; x += 40) grid.emplace_back(x, y);
    }
    grid.emplace_back(kW - 1, kH - 1);
    const cv::Mat fit_k = (cv::Mat_<double>(3, 3) << k[0], 0, k[2], 0, k[4], k[5], 0, 0, 1);
    const cv::TermCriteria converge(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-14);
    cv::undistortPoints(grid, truth, cameraMatrix(), distCoeffs(), cv::noArray(), cameraMatrix(), converge);
    cv::undistortPoints(grid, fitted, fit_k, s.down_lens.dist_coeffs, cv::noArray(), fit_k, converge);
    cv::Point2d mean;
    for (std::size_t i = 0; i < grid.size(); ++i) mean += (fitted[i] - truth[i]) / static_cast<double>(grid.size());
    double worst = 0.0;
    for (std::size_t i = 0; i < grid.size(); ++i) worst = std::max(worst, cv::norm(fitted[i] - truth[i] - mean));
    EXPECT_LT(worst, 1.0) << "undistorted positions off by up to " << worst << " px";
    std::cerr << "undistorted positions within " << worst << " px of the truth (common shift " << mean << ")\n";
  }
  static std::string* dir_;
  static Video* video_;
};
std::string* Calibrate::dir_ = nullptr;
Video* Calibrate::video_ = nullptr;

TEST_F(Calibrate, RecoversTheLensFromProgressiveFrames) {
  ASSERT_GE(video_->poses, 12);
  const std::string out = *dir_ + "/progressive_lens.yaml";
  const CommandResult r = runMonoalt("calibrate --video '" + video_->path + "' --board chessboard:9x6:0.03 --every 1 " +
                                     "--out '" + out + "' --config '" + *dir_ + "/progressive.yaml'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::cerr << r.err;
  const double rms = rmsOf(r.err);
  EXPECT_GT(rms, 0.0) << r.err;
  EXPECT_LT(rms, 0.5) << r.err;
  // Every pose once; its repeats, the empty frames, the blurred and the distant board rejected.
  EXPECT_EQ(countOf(r.err, "views accepted"), video_->poses) << r.err;
  EXPECT_EQ(countOf(r.err, "duplicate"), 2 * video_->poses) << r.err;
  EXPECT_EQ(countOf(r.err, "no board"), 6) << r.err;
  EXPECT_EQ(countOf(r.err, "blurred"), 1) << r.err;
  EXPECT_EQ(countOf(r.err, "too small"), 1) << r.err;
  expectLens(loadFragment(out), 0.01, 0.03);
}

TEST_F(Calibrate, RecoversTheLensFromACharucoBoard) {
  const Video charuco = renderCharucoVideo(*dir_);
  ASSERT_GE(charuco.poses, 12);
  const std::string out = *dir_ + "/charuco_lens.yaml";
  const CommandResult r = runMonoalt("calibrate --video '" + charuco.path + "' --board charuco:8x6:0.03:0.022:4x4_50 " +
                                     "--every 1 --out '" + out + "' --config '" + *dir_ + "/progressive.yaml'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::cerr << r.err;
  EXPECT_LT(rmsOf(r.err), 0.5) << r.err;
  EXPECT_EQ(countOf(r.err, "views accepted"), charuco.poses) << r.err;
  expectLens(loadFragment(out), 0.01, 0.03);
  // The chessboard's pattern is not a ChArUco board of another dictionary.
  expectOneLineError(runMonoalt("calibrate --video '" + charuco.path + "' --board charuco:8x6:0.03:0.022:6x6_250"),
                     "no 8x6 ChArUco board of dictionary 6x6_250 found", 1);
}

TEST_F(Calibrate, InterlacedCalibratesOnOneFieldInFramePixels) {
  // The default camera is interlaced: the corners are found on the top field (every other row)
  // and the result is still in frame pixels.
  const std::string out = *dir_ + "/field_lens.yaml";
  const CommandResult r = runMonoalt("calibrate --video '" + video_->path +
                                     "' --board chessboard:9x6:0.03 --every 1 --out '" + out + "'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::cerr << r.err;
  EXPECT_LT(rmsOf(r.err), 0.5) << r.err;
  EXPECT_GE(countOf(r.err, "views accepted"), 10) << r.err;
  expectLens(loadFragment(out), 0.02, 0.05);
}

TEST_F(Calibrate, FragmentOnStdoutAppendsToAFlightYaml) {
  const CommandResult r = runMonoalt("calibrate --video '" + video_->path + "' --board chessboard:9x6:0.03 " +
                                     "--config '" + *dir_ + "/progressive.yaml'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // A flight.yaml with a down: mapping of its own, the fragment appended: the fragment's keys win.
  const std::string flight = *dir_ + "/flight.yaml";
  std::ofstream(flight) << "down:\n  interlaced: false\n  focal_length_px: 500\n" << r.out;
  runtime::SettingsLoader loader;
  loader.addFile(flight);
  const runtime::Settings s = loader.load();
  EXPECT_TRUE(loader.warnings().empty());
  expectLens(s, 0.01, 0.03);
}

TEST_F(Calibrate, WrongBoardSizeIsOneLine) {
  const CommandResult r = runMonoalt("calibrate --video '" + video_->path + "' --board chessboard:8x5:0.03 --every 3");
  expectOneLineError(r, "no 8x5 chessboard found", 1);
  EXPECT_TRUE(r.out.empty());
}

TEST_F(Calibrate, UnreadableVideoIsOneLine) {
  const std::string junk = *dir_ + "/junk.mkv";
  std::ofstream(junk) << "not a video";
  expectOneLineError(runMonoalt("calibrate --video '" + junk + "' --board chessboard:9x6:0.03"), junk, 1);
  expectOneLineError(runMonoalt("calibrate --video '" + *dir_ + "/missing.mkv' --board chessboard:9x6:0.03"),
                     "missing.mkv", 1);
}

TEST_F(Calibrate, BadBoardSpecIsUsage) {
  expectOneLineError(runMonoalt("calibrate --video '" + video_->path + "' --board chess:9x6"), "chessboard:COLSxROWS",
                     2);
  expectOneLineError(runMonoalt("calibrate --video '" + video_->path + "' --board chessboard:9x6:-1"), "bad board", 2);
}

/// The median raw altitude error of a replay summary, percent (-1: none).
double medianErrorOf(const std::string& summary) {
  std::smatch m;
  const std::regex re("err altitude raw +median ([0-9.]+) %");
  return std::regex_search(summary, m, re) ? std::stod(m[1]) : -1.0;
}

TEST(LensReplay, DistortedFlightNeedsItsLensUndone) {
  // A wide NTSC lens (f = 560 px, the image corners pulled ~40 px inward) over flat ground: the
  // simulator renders every pixel along its undistorted ray and writes down.dist_coeffs into
  // flight.yaml, as monoalt calibrate would measure them.
  const std::string dir = scratchDir("lens_replay");
  const CommandResult sim =
      runMonoalt("simulate --quiet --texture '" + dataPath("textures/aerial_island_town_1.jpg") + "' --out '" + dir +
                 "/b' --duration 4 --altitude 30 --speed 12 --focal 560 --dist-coeffs=-0.3,0.1");
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  ASSERT_NE(readFile(dir + "/b/flight.yaml").find("down.dist_coeffs: [-0.3, 0.1, 0, 0, 0]"), std::string::npos);
  for (const std::string model : {"plane", "paper", "quadratic"}) {
    const std::string set = " --set down.disparity_model=" + model;
    const CommandResult with = runMonoalt("replay --quiet '" + dir + "/b' --no-plot --out '" + dir + "/w_" + model +
                                          "'" + set);
    const CommandResult without = runMonoalt("replay --quiet '" + dir + "/b' --no-plot --out '" + dir + "/o_" +
                                             model + "'" + set + " --set 'down.dist_coeffs=[]'");
    ASSERT_EQ(with.exit_code, 0) << with.output;
    ASSERT_EQ(without.exit_code, 0) << without.output;
    const double good = medianErrorOf(with.out), bad = medianErrorOf(without.out);
    std::cerr << model << ": median altitude error " << good << " % undistorted, " << bad << " % without\n";
    // Measured: plane 0.24 % / 4.5 %, paper 0.67 % / 7.7 % (the same flight through a pinhole
    // lens: 0.22 %, 0.31 %). The quadratic model, read at the centre where the lens's scale is 1,
    // absorbs a radial distortion on level flat ground (0.31 % / 0.29 %): only kept from harm.
    EXPECT_GE(good, 0.0) << with.out;
    EXPECT_LT(good, model == "paper" ? 1.0 : 0.5) << with.out;
    if (model != "quadratic") {
      EXPECT_GT(bad, 3.0) << without.out;
    }
  }
}

TEST(DistanceTable, PairsAtKnownDistancesMakeTheTable) {
  // The paper's calibration (section 4): a target photographed twice, the camera moved by a
  // baseline between the shots, at known distances. Here the true focal length is 820 px and the
  // config says 800 (as a lens's nominal value might): every distance is detected 800/820 short,
  // and the table must map it back.
  const std::string dir = scratchDir("distance_table");
  const double true_focal_px = 820.0, ratio = 800.0 / true_focal_px;
  std::string csv = "first,second,baseline_m,actual_m\n";
  int n = 0;
  for (const double b : {0.30, 0.40}) {
    for (const double z : {20.0, 25.0, 30.0, 35.0, 40.0}) {
      sim::CameraParams cam;
      cam.focal_length_px = true_focal_px;
      cam.interlaced = false;
      sim::FlightParams flight;
      flight.altitude_m = z;
      flight.speed_wobble_mps = 0.0;
      flight.speed_mps = b * flight.frame_rate_hz;  // one frame apart: the baseline
      flight.duration_s = 2.0 / flight.frame_rate_hz;
      flight.ground_sample_m = 0.5 * z / true_focal_px;
      flight.heading_deg = 37.0 * n;  // the target seen from another side each time
      const sim::FlightSimulator simulator(aerialTexture("aerial_island_town_1.jpg"), {}, cam, flight, {});
      // Appends, not a chain of operator+: GCC 12 warns (-Wrestrict, falsely) on the chain here.
      std::string a = "p", c = "p";
      a += std::to_string(n);
      a += "a.png";
      c += std::to_string(n);
      c += "b.png";
      capture::writePng(dir + "/" + a, simulator.renderFrame(0));
      capture::writePng(dir + "/" + c, simulator.renderFrame(1));
      csv += a + "," + c + "," + std::to_string(b) + "," + std::to_string(z) + "\n";
      ++n;
    }
  }
  // A pair of a blank wall measures nothing: left out with a warning, not a row.
  capture::writePng(dir + "/blank.png", cv::Mat(480, 640, CV_8UC3, cv::Scalar(120, 120, 120)));
  csv += "blank.png,blank.png,0.3,22\n";
  std::ofstream(dir + "/pairs.csv") << csv;
  std::ofstream(dir + "/progressive.yaml") << "down:\n  interlaced: false\n";
  const CommandResult r = runMonoalt("calibrate --pairs '" + dir + "/pairs.csv' --config '" + dir +
                                     "/progressive.yaml' --out '" + dir + "/table.csv'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.err.find("pairs.csv:12: pair left out: no valid direction"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("10 of 11 pairs in the table"), std::string::npos) << r.err;
  const std::string text = readFile(dir + "/table.csv");
  const altitude::CalibrationTable table = altitude::CalibrationTable::parseCsv(text, "table.csv");
  int rows = 0;
  for (const std::string& line : splitLines(text)) {
    double b = 0, detected = 0, actual = 0;
    if (std::sscanf(line.c_str(), "%lf,%lf,%lf", &b, &detected, &actual) != 3) continue;
    ++rows;
    EXPECT_NEAR(detected, ratio * actual, 0.005 * actual) << line;
  }
  EXPECT_EQ(rows, 10);
  // Between the rows and at the nearest baseline: a detected 27.0 * ratio m is 27 m.
  EXPECT_NEAR(table.apply(0.33, 27.0 * ratio), 27.0, 0.15);
  EXPECT_NEAR(table.apply(0.41, 37.5 * ratio), 37.5, 0.2);
}

TEST(DistanceTable, BadPairsFileIsOneLine) {
  const std::string dir = scratchDir("distance_table_bad");
  std::ofstream(dir + "/pairs.csv") << "first,second,baseline_m,actual_m\na.png,b.png,0.3,-2\n";
  CommandResult r = runMonoalt("calibrate --pairs '" + dir + "/pairs.csv'");
  expectOneLineError(r, "pairs.csv:2: actual_m must be a positive number, got '-2'", 1);
  std::ofstream(dir + "/pairs.csv") << "first,second,baseline_m,actual_m\nmissing.png,b.png,0.3,20\n";
  r = runMonoalt("calibrate --pairs '" + dir + "/pairs.csv'");
  expectOneLineError(r, "missing.png: cannot read image", 1);
  expectOneLineError(runMonoalt("calibrate --out x.csv"), "give --video (with --board) or --pairs", 2);
}

}  // namespace
}  // namespace monoalt::test
