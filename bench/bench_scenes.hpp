// The benchmark suite's tracks over the real aerial photographs in data/textures/, shared by
// bench_downward and bench_stages so that both time the same pairs.
#pragma once

#include <opencv2/core.hpp>

namespace monoalt::bench {

/// Where each photograph (at half size) has every one of the 140 blocks of a 640x480 field
/// featured, and the motion of its track (odd v: a half-row shift on the interlaced field grid).
struct Scene {
  const char* name;
  const char* texture;
  cv::Point origin;
  cv::Point motion;
};
inline const Scene kScenes[] = {{"roads", "aerial_construction_roads_1.jpg", {700, 700}, {3, -12}},
                                {"farm", "aerial_farm_road_nir_1.jpg", {200, 200}, {-5, 9}},
                                {"town", "aerial_island_town_1.jpg", {1000, 200}, {8, 7}}};

}  // namespace monoalt::bench
