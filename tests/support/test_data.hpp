// Test fixtures: paths into data/ and the real photographs, loaded once and cached.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace monoalt::test {

/// Absolute path of a file under the repository's data/ directory.
std::string dataPath(const std::string& relative);

/// A real aerial photograph from data/textures (e.g. "aerial_island_town_1.jpg"), BGR,
/// downscaled by `scale` (area interpolation). Cached per (name, scale).
const cv::Mat& aerialTexture(const std::string& name, double scale = 1.0);

/// Names of the aerial photographs shipped in data/textures.
const std::vector<std::string>& aerialTextureNames();

/// A grey 8-bit crop of size (w, h) from a texture at (x, y).
cv::Mat greyCrop(const cv::Mat& bgr, int x, int y, int w, int h);

/// Reads a whole file into a string; fails the test (ADD_FAILURE) if it cannot.
std::string readFile(const std::string& path);

/// The lines of a text, CRLF or LF, without their line ends.
std::vector<std::string> splitLines(const std::string& text);

}  // namespace monoalt::test

#include <map>

namespace monoalt::test {

/// Writes `text` to `path` (binary) and returns the path; fails the test if it cannot.
std::string writeFile(const std::string& path, const std::string& text);

/// A numeric CSV by column name (non-numeric cells such as "AUTO" read as NaN).
std::map<std::string, std::vector<double>> readCsvColumns(const std::string& path);

}  // namespace monoalt::test
