// Test fixtures: paths into data/ and cached real photographs.
#include "support/test_data.hpp"

#include <cstdlib>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace monoalt::test {

std::string dataPath(const std::string& relative) { return std::string(MONOALT_DATA_DIR) + "/" + relative; }

const cv::Mat& aerialTexture(const std::string& name, double scale) {
  static std::map<std::pair<std::string, double>, cv::Mat> cache;
  auto key = std::make_pair(name, scale);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  cv::Mat img = cv::imread(dataPath("textures/" + name), cv::IMREAD_COLOR);
  if (img.empty()) throw std::runtime_error("cannot read texture " + dataPath("textures/" + name));
  if (scale != 1.0) {
    cv::Mat small;
    cv::resize(img, small, cv::Size(), scale, scale, cv::INTER_AREA);
    img = small;
  }
  return cache.emplace(key, img).first->second;
}

const std::vector<std::string>& aerialTextureNames() {
  static const std::vector<std::string> names = {"aerial_construction_roads_1.jpg",
                                                 "aerial_farm_road_nir_1.jpg", "aerial_island_town_1.jpg"};
  return names;
}

cv::Mat greyCrop(const cv::Mat& bgr, int x, int y, int w, int h) {
  cv::Mat grey;
  cv::cvtColor(bgr(cv::Rect(x, y, w, h)), grey, cv::COLOR_BGR2GRAY);
  return grey;
}

std::string readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    ADD_FAILURE() << "cannot read " << path;
    return {};
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace monoalt::test

namespace monoalt::test {

std::string writeFile(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  if (!out) ADD_FAILURE() << "cannot write " << path;
  return path;
}

std::vector<std::string> splitLines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    out.push_back(line);
  }
  return out;
}

std::map<std::string, std::vector<double>> readCsvColumns(const std::string& path) {
  std::map<std::string, std::vector<double>> out;
  std::istringstream in(readFile(path));
  std::string line;
  std::vector<std::string> names;
  if (!std::getline(in, line)) return out;
  {
    std::istringstream hs(line);
    std::string name;
    while (std::getline(hs, name, ',')) names.push_back(name);
  }
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string cell;
    for (std::size_t i = 0; i < names.size() && std::getline(ls, cell, ','); ++i) {
      char* end = nullptr;
      const double v = std::strtod(cell.c_str(), &end);
      out[names[i]].push_back(end == cell.c_str() ? std::numeric_limits<double>::quiet_NaN() : v);
    }
  }
  return out;
}

}  // namespace monoalt::test
