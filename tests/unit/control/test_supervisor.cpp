// Tests of the MANUAL/AUTO supervisor and its failsafe timeouts (SPEC section 7).
#include "monoalt/control/supervisor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace monoalt::control {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kNow_s = 1'700'000'000.0;  // a realistic UTC (2023-11-14)

ControlInput freshInput(double altitude_m, double roll_deg) {
  ControlInput in;
  in.utc_s = kNow_s;
  in.altitude_m = altitude_m;
  in.altitude_utc_s = kNow_s;
  in.roll_deg = roll_deg;
  in.roll_utc_s = kNow_s;
  return in;
}

Supervisor autoSupervisor(SupervisorParams params = {}) {
  Supervisor s(params);
  EXPECT_TRUE(s.requestMode(Mode::automatic).accepted);
  return s;
}

TEST(Supervisor, StartsManual) {
  const Supervisor s(SupervisorParams{});
  EXPECT_EQ(s.mode(), Mode::manual);
  EXPECT_STREQ(modeName(s.mode()), "MANUAL");
  EXPECT_STREQ(modeName(Mode::automatic), "AUTO");
}

TEST(Supervisor, AutoRefusedWithTheCallersReason) {
  Supervisor s(SupervisorParams{});
  const ModeChange change = s.requestMode(Mode::automatic, false, "no valid altitude");
  EXPECT_FALSE(change.accepted);
  EXPECT_EQ(change.reason, "no valid altitude");
  EXPECT_EQ(s.mode(), Mode::manual);
}

TEST(Supervisor, AutoRefusedWithoutReasonStillSaysWhy) {
  Supervisor s(SupervisorParams{});
  const ModeChange change = s.requestMode(Mode::automatic, false);
  EXPECT_FALSE(change.accepted);
  EXPECT_FALSE(change.reason.empty());
}

TEST(Supervisor, RefusedAutoKeepsAutoIfAlreadyAuto) {
  // A refused request changes nothing: it is not a failsafe (those are per-axis, in update()).
  Supervisor s = autoSupervisor();
  EXPECT_FALSE(s.requestMode(Mode::automatic, false, "no skyline").accepted);
  EXPECT_EQ(s.mode(), Mode::automatic);
}

TEST(Supervisor, ManualAlwaysAccepted) {
  Supervisor s = autoSupervisor();
  const ModeChange change = s.requestMode(Mode::manual, false, "ignored");
  EXPECT_TRUE(change.accepted);
  EXPECT_TRUE(change.reason.empty());
  EXPECT_EQ(s.mode(), Mode::manual);
  EXPECT_TRUE(s.requestMode(Mode::manual).accepted);  // MANUAL -> MANUAL too
}

TEST(Supervisor, ManualIsAlwaysNeutralButReportsDeltaH) {
  const Supervisor s(SupervisorParams{});
  const ControlOutput out = s.update(freshInput(20.0, 30.0));  // would be 4.996 / 1.0 in AUTO
  EXPECT_EQ(out.mode, Mode::manual);
  EXPECT_DOUBLE_EQ(out.utc_s, kNow_s);
  EXPECT_DOUBLE_EQ(out.pitch_v, 2.5);
  EXPECT_DOUBLE_EQ(out.roll_v, 2.5);
  EXPECT_DOUBLE_EQ(out.delta_h_m, 10.0);
  EXPECT_FALSE(out.pitch_failsafe);
  EXPECT_FALSE(out.roll_failsafe);

  const ControlOutput none = s.update(ControlInput{});
  EXPECT_TRUE(std::isnan(none.delta_h_m));
  EXPECT_DOUBLE_EQ(none.pitch_v, 2.5);
  EXPECT_DOUBLE_EQ(none.roll_v, 2.5);
}

TEST(Supervisor, AutoAppliesTable1AndRollLaw) {
  SupervisorParams params;
  params.pitch.target_altitude_m = 30.0;
  params.roll.gain_v_per_deg = 0.05;
  const Supervisor s = autoSupervisor(params);
  const ControlOutput out = s.update(freshInput(34.0, 10.0));
  EXPECT_EQ(out.mode, Mode::automatic);
  EXPECT_DOUBLE_EQ(out.delta_h_m, -4.0);
  EXPECT_DOUBLE_EQ(out.pitch_v, 1.668);  // Table 1: floor(-4/2)*0.416 + 2.5
  EXPECT_DOUBLE_EQ(out.roll_v, 2.0);     // 2.5 - 0.05*10
  EXPECT_FALSE(out.pitch_failsafe);
  EXPECT_FALSE(out.roll_failsafe);
}

TEST(Supervisor, AutoHonoursPolarity) {
  SupervisorParams params;
  params.pitch.invert = true;
  params.roll.invert = true;
  const Supervisor s = autoSupervisor(params);
  const ControlOutput out = s.update(freshInput(34.0, 10.0));
  EXPECT_NEAR(out.pitch_v, 5.0 - 1.668, 1e-12);
  EXPECT_NEAR(out.roll_v, 3.0, 1e-12);
}

// Failsafe at the timeout boundary: age <= timeout is used, age > timeout is neutral. Times are
// built so that now - stamp is exactly the intended age in double arithmetic.
struct AgeRow {
  const char* name;
  double age_s;
  bool failsafe;
};

const AgeRow kAgeRows[] = {
    {"fresh", 0.0, false},
    {"quarter", 0.25, false},
    {"exactly at timeout", 0.5, false},
    {"just past timeout", 0.5 + 1.0 / 1024.0, true},
    {"one second", 1.0, true},
    {"stamped in the future", -0.125, false},
};

TEST(Supervisor, AltitudeTimeoutBoundary) {
  SupervisorParams params;
  params.altitude_timeout_s = 0.5;
  params.skyline_timeout_s = 100.0;
  const Supervisor s = autoSupervisor(params);
  for (const auto& row : kAgeRows) {
    SCOPED_TRACE(row.name);
    ControlInput in = freshInput(20.0, 0.0);  // dH = +10 -> 4.996 when used
    in.altitude_utc_s = 1024.0;
    in.utc_s = 1024.0 + row.age_s;
    in.roll_utc_s = in.utc_s;
    ASSERT_EQ(in.utc_s - in.altitude_utc_s, row.age_s);
    const ControlOutput out = s.update(in);
    EXPECT_EQ(out.pitch_failsafe, row.failsafe);
    EXPECT_DOUBLE_EQ(out.pitch_v, row.failsafe ? 2.5 : 4.996);
    EXPECT_FALSE(out.roll_failsafe);  // the other axis is unaffected
    EXPECT_DOUBLE_EQ(out.delta_h_m, 10.0);  // still reported for telemetry
  }
}

TEST(Supervisor, SkylineTimeoutBoundary) {
  SupervisorParams params;
  params.altitude_timeout_s = 100.0;
  params.skyline_timeout_s = 0.5;
  const Supervisor s = autoSupervisor(params);
  for (const auto& row : kAgeRows) {
    SCOPED_TRACE(row.name);
    ControlInput in = freshInput(30.0, -20.0);  // roll 3.5 V when used
    in.roll_utc_s = 1024.0;
    in.utc_s = 1024.0 + row.age_s;
    in.altitude_utc_s = in.utc_s;
    ASSERT_EQ(in.utc_s - in.roll_utc_s, row.age_s);
    const ControlOutput out = s.update(in);
    EXPECT_EQ(out.roll_failsafe, row.failsafe);
    EXPECT_NEAR(out.roll_v, row.failsafe ? 2.5 : 3.5, 1e-12);
    EXPECT_FALSE(out.pitch_failsafe);
    EXPECT_DOUBLE_EQ(out.pitch_v, 2.5);  // dH = 0 in Table 1, not a failsafe
  }
}

struct MissingRow {
  const char* name;
  ControlInput in;
  bool pitch_failsafe;
  bool roll_failsafe;
};

TEST(Supervisor, MissingInputsAreFailsafes) {
  auto with = [](auto edit) {
    ControlInput in = freshInput(20.0, -20.0);
    edit(in);
    return in;
  };
  const MissingRow rows[] = {
      {"all present", freshInput(20.0, -20.0), false, false},
      {"no altitude yet", with([](ControlInput& in) { in.altitude_m = kNaN; }), true, false},
      {"altitude time NaN", with([](ControlInput& in) { in.altitude_utc_s = kNaN; }), true, false},
      {"no roll yet", with([](ControlInput& in) { in.roll_deg = kNaN; }), false, true},
      {"roll time NaN", with([](ControlInput& in) { in.roll_utc_s = kNaN; }), false, true},
      {"tick time NaN", with([](ControlInput& in) { in.utc_s = kNaN; }), true, true},
      {"infinite altitude",
       with([](ControlInput& in) { in.altitude_m = std::numeric_limits<double>::infinity(); }),
       true, false},
      {"nothing at all", ControlInput{}, true, true},
  };
  const Supervisor s = autoSupervisor();
  for (const auto& row : rows) {
    SCOPED_TRACE(row.name);
    const ControlOutput out = s.update(row.in);
    EXPECT_EQ(out.mode, Mode::automatic);
    EXPECT_EQ(out.pitch_failsafe, row.pitch_failsafe);
    EXPECT_EQ(out.roll_failsafe, row.roll_failsafe);
    EXPECT_NEAR(out.pitch_v, row.pitch_failsafe ? 2.5 : 4.996, 1e-12);
    EXPECT_NEAR(out.roll_v, row.roll_failsafe ? 2.5 : 3.5, 1e-12);
  }
}

TEST(Supervisor, UpdateIsPureAndDeterministic) {
  const Supervisor s = autoSupervisor();
  const ControlInput in = freshInput(27.3, 4.2);
  const ControlOutput a = s.update(in);
  const ControlOutput b = s.update(in);
  EXPECT_EQ(a.pitch_v, b.pitch_v);
  EXPECT_EQ(a.roll_v, b.roll_v);
  EXPECT_EQ(a.delta_h_m, b.delta_h_m);
  EXPECT_EQ(s.mode(), Mode::automatic);
}

TEST(Supervisor, NeutralIsManualAtTwoPointFive) {
  const ControlOutput out = Supervisor::neutral(kNow_s);
  EXPECT_DOUBLE_EQ(out.utc_s, kNow_s);
  EXPECT_EQ(out.mode, Mode::manual);
  EXPECT_DOUBLE_EQ(out.pitch_v, 2.5);
  EXPECT_DOUBLE_EQ(out.roll_v, 2.5);
  EXPECT_TRUE(std::isnan(out.delta_h_m));
  EXPECT_FALSE(out.pitch_failsafe);
  EXPECT_FALSE(out.roll_failsafe);
}

}  // namespace
}  // namespace monoalt::control
