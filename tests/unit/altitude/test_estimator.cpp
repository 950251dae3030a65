// AltitudeEstimator: an altitude outside the configured range is never reported valid (issue 14).
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "monoalt/altitude/estimator.hpp"
#include "monoalt/vision/direction.hpp"

namespace monoalt::altitude {
namespace {

constexpr double kDt_s = 1001.0 / 30000.0;
constexpr double kDisparityPx = 9.0;

/// Every block shows the same translation, as over flat ground: eq. 3 gives f v dt / 9 px.
vision::MotionField flatGround() {
  vision::MotionField field;
  std::vector<vision::MotionVector> vectors;
  for (int r = 0; r < 7; ++r) {
    for (int c = 0; c < 20; ++c) {
      vision::BlockMotion b;
      b.centre_px = {15.5 + 32.0 * c, 31.0 + 64.0 * r};
      b.status = vision::BlockStatus::trusted;
      b.v_px = -kDisparityPx;
      b.direction_vector = true;
      field.blocks.push_back(b);
      vectors.push_back({b.u_px, b.v_px, b.centre_px});
    }
  }
  field.trusted_blocks = field.feature_blocks = static_cast<int>(field.blocks.size());
  field.direction = vision::findDirection(vectors, {319.5, 239.5}, {});
  return field;
}

struct RangeCase {
  const char* name;
  double altitude_m;  ///< what eq. 3 gives with the GPS speed of this row
  bool valid;
};

void PrintTo(const RangeCase& c, std::ostream* os) { *os << c.name; }

class AltitudeRange : public ::testing::TestWithParam<RangeCase> {};

TEST_P(AltitudeRange, OutsideTheRangeIsNeverValid) {
  const RangeCase& c = GetParam();
  const vision::MotionField field = flatGround();
  ASSERT_TRUE(field.direction.valid);
  gps::SpeedSample speed;
  speed.valid = true;
  speed.speed_mps = c.altitude_m * kDisparityPx / 800.0 / kDt_s;
  AltitudeParams params;  // [1, 1000] m, min speed 3 m/s
  params.min_speed_mps = 0.0;
  AltitudeEstimator estimator(params, {});
  const AltitudeSample s = estimator.update(field, 0.0, kDt_s, speed);
  EXPECT_NEAR(s.altitude_raw_m, c.altitude_m, 1e-6 * c.altitude_m);
  EXPECT_EQ(s.valid, c.valid) << s.reason;
  if (c.valid) {
    EXPECT_TRUE(s.reason.empty()) << s.reason;
  } else {
    EXPECT_EQ(s.reason.rfind("altitude implausible (", 0), 0u) << s.reason;
    EXPECT_TRUE(std::isnan(s.altitude_m)) << "an implausible altitude never reaches the filter";
  }
}

INSTANTIATE_TEST_SUITE_P(Bounds, AltitudeRange,
                         ::testing::Values(RangeCase{"h30", 30.0, true}, RangeCase{"h999", 999.0, true},
                                           RangeCase{"h1001", 1001.0, false}, RangeCase{"speed_1000x", 30'000.0, false},
                                           RangeCase{"h1_1", 1.1, true}, RangeCase{"h0_9", 0.9, false}),
                         [](const ::testing::TestParamInfo<RangeCase>& p) { return std::string(p.param.name); });

TEST(AltitudeRangeParams, TheRangeIsAParameter) {
  AltitudeParams params;
  params.max_altitude_m = 20.0;
  AltitudeEstimator estimator(params, {});
  gps::SpeedSample speed;
  speed.valid = true;
  speed.speed_mps = 30.0 * kDisparityPx / 800.0 / kDt_s;
  EXPECT_FALSE(estimator.update(flatGround(), 0.0, kDt_s, speed).valid);
}

}  // namespace
}  // namespace monoalt::altitude
