// Table-driven tests of the Table 1 pitch law and the roll law (SPEC section 7), boundaries included.
#include "monoalt/control/laws.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace monoalt::control {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kTarget_m = 30.0;

// One row per case, ArduPilot style. The voltage is the Table 1 formula worked out by hand:
// floor(dH/2) * 0.416 + 2.5. Altitude = 30 m - dH with values chosen so the subtraction in the
// law gives dH back exactly (or on the intended side of the boundary).
struct PitchRow {
  const char* name;
  double altitude_m;
  double expected_v;
};

const PitchRow kPitchRows[] = {
    // dH <= -10: full nose down.
    {"dH=-huge", 1e300, 0.004},
    {"dH=-1000", 1030.0, 0.004},
    {"dH=-10.01", 40.01, 0.004},
    {"dH=-10 exactly", 40.0, 0.004},
    // -10 < dH < 0: floor(-5) .. floor(-0.0005) = -1.
    {"dH=-10+eps", std::nextafter(40.0, 0.0), 0.42},  // 2.5 + (-5)*0.416
    {"dH=-9.99", 39.99, 0.42},                        // floor(-4.995) = -5
    {"dH=-8.5", 38.5, 0.42},                          // floor(-4.25) = -5
    {"dH=-8", 38.0, 0.836},                           // 2.5 + (-4)*0.416
    {"dH=-6", 36.0, 1.252},                           // 2.5 + (-3)*0.416
    {"dH=-4", 34.0, 1.668},                           // 2.5 + (-2)*0.416
    {"dH=-3", 33.0, 1.668},                           // floor(-1.5) = -2
    {"dH=-2.01", 32.01, 1.668},                       // floor(-1.005) = -2
    {"dH=-2", 32.0, 2.084},                           // 2.5 + (-1)*0.416
    {"dH=-1.99", 31.99, 2.084},                       // floor(-0.995) = -1
    {"dH=-0.1", 30.1, 2.084},                         // floor(-0.05) = -1
    {"dH=-0.001", 30.001, 2.084},                     // floor(-0.0005) = -1
    // dH == 0: neutral.
    {"dH=0", 30.0, 2.5},
    // 0 < dH < 10: floor(0.0005) = 0 .. floor(4.995) = 4.
    {"dH=+0.001", 29.999, 2.5},  // 2.5 + 0*0.416
    {"dH=1.99", 28.01, 2.5},     // floor(0.995) = 0
    {"dH=2", 28.0, 2.916},       // 2.5 + 1*0.416
    {"dH=3.99", 26.01, 2.916},   // floor(1.995) = 1
    {"dH=4", 26.0, 3.332},       // 2.5 + 2*0.416
    {"dH=6", 24.0, 3.748},       // 2.5 + 3*0.416
    {"dH=8", 22.0, 4.164},       // 2.5 + 4*0.416
    {"dH=9.99", 20.01, 4.164},   // floor(4.995) = 4
    {"dH=10-eps", std::nextafter(20.0, 30.0), 4.164},
    // dH >= 10: full nose up.
    {"dH=10 exactly", 20.0, 4.996},
    {"dH=10.01", 19.99, 4.996},
    {"dH=30 (on the ground)", 0.0, 4.996},
    {"dH=+huge", -1e300, 4.996},
    // Broken altitude: neutral, never a full-stick command.
    {"NaN altitude", kNaN, 2.5},
    {"+inf altitude", kInf, 2.5},
    {"-inf altitude", -kInf, 2.5},
};

TEST(PitchLawTable1, EveryRow) {
  const PitchLawParams params{kTarget_m, false};
  for (const auto& row : kPitchRows) {
    SCOPED_TRACE(row.name);
    EXPECT_DOUBLE_EQ(pitchVoltage(row.altitude_m, params), row.expected_v);
  }
}

TEST(PitchLawTable1, InvertMirrorsEveryRowAboutNeutral) {
  const PitchLawParams params{kTarget_m, true};
  for (const auto& row : kPitchRows) {
    SCOPED_TRACE(row.name);
    const double v = pitchVoltage(row.altitude_m, params);
    EXPECT_NEAR(v, 5.0 - row.expected_v, 1e-12);
    EXPECT_GE(v, kMin_v);
    EXPECT_LE(v, kMax_v);
  }
}

TEST(PitchLawTable1, InvertedEndsAreExactlyTheLegalEnds) {
  const PitchLawParams params{kTarget_m, true};
  EXPECT_DOUBLE_EQ(pitchVoltage(40.0, params), 4.996);  // too high, inverted servo
  EXPECT_DOUBLE_EQ(pitchVoltage(20.0, params), 0.004);  // too low, inverted servo
  EXPECT_DOUBLE_EQ(pitchVoltage(30.0, params), 2.5);
  EXPECT_DOUBLE_EQ(pitchVoltage(32.0, params), 2.916);  // dH = -2 -> 2.084 mirrored
}

TEST(PitchLawTable1, DeltaIsTargetMinusAltitude) {
  // dH = FH - DH (Table 1): the target moves the table, not the altitude alone.
  const PitchLawParams params{50.0, false};
  EXPECT_DOUBLE_EQ(pitchVoltage(50.0, params), 2.5);
  EXPECT_DOUBLE_EQ(pitchVoltage(46.0, params), 3.332);  // dH = +4
  EXPECT_DOUBLE_EQ(pitchVoltage(40.0, params), 4.996);  // dH = +10
  EXPECT_DOUBLE_EQ(pitchVoltage(30.0, PitchLawParams{kNaN, false}), 2.5);  // no target: neutral
}

TEST(PitchLawTable1, MonotoneAndInRangeOverASweep) {
  const PitchLawParams params{kTarget_m, false};
  double previous_v = kMax_v;
  for (double h = 0.0; h <= 60.0; h += 0.037) {
    const double v = pitchVoltage(h, params);
    ASSERT_GE(v, kMin_v);
    ASSERT_LE(v, kMax_v);
    ASSERT_LE(v, previous_v) << "higher altitude must never command more nose-up, h=" << h;
    previous_v = v;
  }
}

struct RollRow {
  const char* name;
  double roll_deg;
  double gain_v_per_deg;
  bool invert;
  double expected_v;
};

const RollRow kRollRows[] = {
    {"level", 0.0, 0.05, false, 2.5},
    {"right wing down 10", 10.0, 0.05, false, 2.0},    // 2.5 - 0.05*10
    {"left wing down 10", -10.0, 0.05, false, 3.0},    // 2.5 + 0.05*10
    {"right 40 (just below clamp)", 40.0, 0.05, false, 0.5},
    {"right 49.92 -> exactly low end", 49.92, 0.05, false, 0.004},
    {"right 60 clamps low", 60.0, 0.05, false, 0.004},
    {"left 49.92 -> exactly high end", -49.92, 0.05, false, 4.996},
    {"left 60 clamps high", -60.0, 0.05, false, 4.996},
    {"+inf clamps low", kInf, 0.05, false, 0.004},
    {"-inf clamps high", -kInf, 0.05, false, 4.996},
    {"NaN roll", kNaN, 0.05, false, 2.5},
    {"gain 0.1", 5.0, 0.1, false, 2.0},                // 2.5 - 0.1*5
    {"inverted level", 0.0, 0.05, true, 2.5},
    {"inverted right 10", 10.0, 0.05, true, 3.0},      // 5 - 2.0
    {"inverted left 10", -10.0, 0.05, true, 2.0},      // 5 - 3.0
    {"inverted right 60", 60.0, 0.05, true, 4.996},
    {"inverted left 60", -60.0, 0.05, true, 0.004},
    {"inverted NaN", kNaN, 0.05, true, 2.5},
};

TEST(RollLaw, EveryRow) {
  for (const auto& row : kRollRows) {
    SCOPED_TRACE(row.name);
    const double v = rollVoltage(row.roll_deg, RollLawParams{row.gain_v_per_deg, row.invert});
    EXPECT_NEAR(v, row.expected_v, 1e-12);
    EXPECT_GE(v, kMin_v);
    EXPECT_LE(v, kMax_v);
  }
}

struct ClampRow {
  const char* name;
  double in_v;
  double expected_v;
};

const ClampRow kClampRows[] = {
    {"NaN", kNaN, 2.5},
    {"-inf", -kInf, 0.004},
    {"+inf", kInf, 4.996},
    {"negative", -1.0, 0.004},
    {"zero", 0.0, 0.004},
    {"low end", 0.004, 0.004},
    {"inside", 1.234, 1.234},
    {"neutral", 2.5, 2.5},
    {"high end", 4.996, 4.996},
    {"five", 5.0, 4.996},
    {"huge", 1e300, 4.996},
};

TEST(ClampVoltage, EveryRow) {
  for (const auto& row : kClampRows) {
    SCOPED_TRACE(row.name);
    EXPECT_DOUBLE_EQ(clampVoltage(row.in_v), row.expected_v);
  }
}

}  // namespace
}  // namespace monoalt::control
