// FlightSession: the held-frame rule, AUTO refusals, failsafes, the blind-pair rule and MANUAL,
// as table rows on a short simulated flight (both cameras on one body), no threads or gpsd.
#include "monoalt/session/flight_session.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "monoalt/control/laws.hpp"
#include "monoalt/core/time.hpp"
#include "monoalt/gps/nmea.hpp"
#include "monoalt/sim/flight.hpp"
#include "monoalt/sim/forward_camera.hpp"

namespace monoalt::session {
namespace {

constexpr double kStart_s = 1780000000.0;

/// Both cameras of a 2.5 s level flight at 30 m, 10 m/s; each frame rendered once, when a test
/// first needs it (ctest runs every test in its own process).
class Flight {
public:
  Flight()
      : texture_(cv::imread(std::string(MONOALT_DATA_DIR) + "/textures/aerial_island_town_1.jpg")),
        sky_(cv::imread(std::string(MONOALT_DATA_DIR) + "/horizon/horizon_sea_island_1.jpg")),
        down_sim_(texture_, {}, {}, downParams(), {}),
        forward_sim_(sim::HorizonScene::line, sky_, texture_, forwardParams(), levelAttitude()),
        down_(static_cast<std::size_t>(down_sim_.frameCount())),
        forward_(static_cast<std::size_t>(forward_sim_.frameCount())),
        fixes_(gps::parseNmea(down_sim_.nmeaLog()).fixes) {}

  [[nodiscard]] std::size_t downCount() const { return down_.size(); }
  [[nodiscard]] std::size_t forwardCount() const { return forward_.size(); }
  const core::Frame& down(std::size_t k) {
    if (down_[k].image.empty()) {
      const int i = static_cast<int>(k);
      down_[k] = {down_sim_.frameUtc(i), i, down_sim_.renderFrame(i)};
    }
    return down_[k];
  }
  const core::Frame& forward(std::size_t k) {
    if (forward_[k].image.empty()) {
      const int i = static_cast<int>(k);
      forward_[k] = {forward_sim_.frameUtc(i), i, forward_sim_.renderFrame(i)};
    }
    return forward_[k];
  }
  [[nodiscard]] double forwardUtc(std::size_t k) const { return forward_sim_.frameUtc(static_cast<int>(k)); }
  [[nodiscard]] double downUtc(std::size_t k) const { return down_sim_.frameUtc(static_cast<int>(k)); }
  [[nodiscard]] const std::vector<core::GpsFix>& fixes() const { return fixes_; }

private:
  static sim::FlightParams downParams() {
    sim::FlightParams p;
    p.duration_s = 2.5;
    p.start_utc_s = kStart_s;
    return p;
  }
  static sim::ForwardCameraParams forwardParams() {
    sim::ForwardCameraParams cam;
    cam.start_utc_s = kStart_s + 0.0137;
    cam.duration_s = 2.5;
    return cam;
  }
  static sim::AttitudeProfile levelAttitude() {
    sim::AttitudeProfile level;
    level.start_utc_s = kStart_s;
    return level;
  }
  cv::Mat texture_, sky_;
  sim::FlightSimulator down_sim_;
  sim::ForwardCameraSimulator forward_sim_;
  std::vector<core::Frame> down_, forward_;
  std::vector<core::GpsFix> fixes_;
};

Flight& flight() {
  static Flight f;
  return f;
}

/// "D3", "F7": an event of the recorder below (no operator+ on literals: GCC 12 warns wrongly).
std::string event(char kind, std::size_t index) {
  std::string e(1, kind);
  e += std::to_string(index);
  return e;
}

/// Records what the session measured, in order: "D<frame>" and "F<frame>".
struct Recorder final : SessionListener {
  std::vector<std::string> order;
  std::vector<altitude::AltitudeSample> altitudes;
  std::vector<SkylineSample> skylines;
  void altitudeMeasured(const core::Frame& frame, const altitude::AltitudeSample& s,
                        const vision::MotionField&) override {
    order.push_back(event('D', static_cast<std::size_t>(frame.index)));
    altitudes.push_back(s);
  }
  void skylineMeasured(const core::Frame& frame, const SkylineSample& s) override {
    order.push_back(event('F', static_cast<std::size_t>(frame.index)));
    skylines.push_back(s);
  }
};

SessionSettings defaults() {
  SessionSettings s;
  s.finalise();
  return s;
}

FlightSession makeSession(const SessionSettings& settings, bool has_forward, Recorder& rec) {
  FlightSession session(settings, has_forward, gps::GroundSpeedEstimator(flight().fixes(), settings.speed), {});
  session.setListener(&rec);
  return session;
}

/// The two streams merged by time, as replay feeds them; `forward_frames` of them at most.
void feedMerged(FlightSession& session, std::size_t down_frames, std::size_t forward_frames) {
  Flight& f = flight();
  std::size_t d = 0, k = 0;
  while (d < down_frames || k < forward_frames) {
    if (k < forward_frames && (d >= down_frames || f.forwardUtc(k) < f.downUtc(d))) {
      session.onForwardFrame(f.forward(k++));
    } else {
      session.onDownFrame(f.down(d++));
    }
  }
}

TEST(DownFrameReady, RowsOfTheHeldFrameRule) {
  const double nan = core::kNaN;
  struct Row {
    double lag_s, latest_forward_s, now_s;
    bool ready;
    const char* why;
  };
  const Row rows[] = {
      {0.0, nan, nan, false, "no forward frame yet"},
      {0.0, 10.0, nan, false, "a forward frame at the frame's own time is not after it"},
      {0.0, 10.0001, nan, true, "the forward field after the frame's (top) field is in"},
      {0.0167, 10.01, nan, false, "a bottom field waits for the forward field after it"},
      {0.1, 10.05, nan, false, "window wait: forward frames not yet past the window"},
      {0.1, 10.1, nan, false, "a forward frame exactly at the lag may still be followed by one it needs"},
      {0.1, 10.1001, nan, true, "a forward frame past the lag: every fix it can use is in"},
      {0.0, 9.99, 10.0349, false, "the clock not yet past the longest hold"},
      {0.0, 9.99, 10.035, true, "held for lag + kMaxAttitudeHold_s: measured without the late frame"},
      {0.0, nan, 10.035, true, "a forward camera that never delivered does not stall the altitude"},
  };
  for (const Row& r : rows) {
    EXPECT_EQ(downFrameReady(10.0, r.lag_s, r.latest_forward_s, r.now_s), r.ready) << r.why;
  }
}

TEST(FlightSession, HoldsADownwardFrameUntilTheForwardFrameAfterItsLag) {
  Flight& f = flight();
  Recorder rec;
  SessionSettings window = defaults();
  window.attitude.wait = AttitudeSettings::Wait::window;
  FlightSession session = makeSession(window, true, rec);
  EXPECT_TRUE(session.holdsDownFrames());
  EXPECT_EQ(session.attitudeLag(), window.attitude.smoothing.half_window_s);
  session.onDownFrame(f.down(0));
  EXPECT_TRUE(rec.order.empty());
  EXPECT_EQ(session.state().held_frames, 1U);
  std::size_t k = 0;
  while (f.forwardUtc(k) <= f.down(0).utc_s + session.attitudeLag()) session.onForwardFrame(f.forward(k++));
  EXPECT_EQ(rec.order.size(), k) << "only skylines while the frame waits";
  session.onForwardFrame(f.forward(k));
  ASSERT_EQ(rec.order.size(), k + 2);
  EXPECT_EQ(rec.order[k], event('F', k));
  EXPECT_EQ(rec.order[k + 1], "D0") << "measured right after the forward frame whose fix it needs";
  EXPECT_EQ(session.state().held_frames, 0U);
}

TEST(FlightSession, HeldFramesAreMeasuredInTimeOrderAndEachOnce) {
  Recorder rec;
  FlightSession session = makeSession(defaults(), true, rec);
  feedMerged(session, 30, 30);
  session.finish();
  std::vector<std::string> downs;
  for (const std::string& e : rec.order) {
    if (e[0] == 'D') downs.push_back(e);
  }
  ASSERT_EQ(downs.size(), 30U);
  for (std::size_t i = 0; i < 30; ++i) EXPECT_EQ(downs[i], event('D', i));
}

TEST(FlightSession, AStalledForwardCameraDelaysTheAltitudeByTheLongestHoldOnly) {
  Flight& f = flight();
  Recorder rec;
  FlightSession session = makeSession(defaults(), true, rec);
  session.onDownFrame(f.down(0));
  session.onDownFrame(f.down(1));
  const double deadline = f.down(0).utc_s + session.attitudeLag() + kMaxAttitudeHold_s;
  session.expire(deadline - 1e-3);
  EXPECT_TRUE(rec.order.empty());
  session.expire(deadline);
  ASSERT_EQ(rec.order.size(), 1U);
  EXPECT_EQ(rec.order[0], "D0");
  session.expire(f.down(1).utc_s + session.attitudeLag() + kMaxAttitudeHold_s);
  EXPECT_EQ(rec.order.size(), 2U);
}

TEST(FlightSession, NoHoldWithoutCompensationOrAfterTheForwardStreamEnded) {
  Flight& f = flight();
  SessionSettings off = defaults();
  off.attitude.mode = AttitudeSettings::Mode::off;
  Recorder rec_off;
  FlightSession no_compensation = makeSession(off, true, rec_off);
  EXPECT_FALSE(no_compensation.holdsDownFrames());
  no_compensation.onDownFrame(f.down(0));
  EXPECT_EQ(rec_off.order.size(), 1U);

  Recorder rec_none;
  FlightSession no_forward = makeSession(defaults(), false, rec_none);
  no_forward.onDownFrame(f.down(0));
  EXPECT_EQ(rec_none.order.size(), 1U);

  Recorder rec;
  FlightSession ended = makeSession(defaults(), true, rec);
  ended.onDownFrame(f.down(0));
  EXPECT_TRUE(rec.order.empty());
  ended.forwardEnded();
  ended.onDownFrame(f.down(1));
  EXPECT_EQ(rec.order, (std::vector<std::string>{"D0", "D1"}));
}

SessionSettings autopilotMode() {
  SessionSettings s = defaults();
  s.attitude.mode = AttitudeSettings::Mode::mavlink;
  return s;
}

TEST(FlightSession, AutopilotModeWithoutAttitudeMeasuresAsOffAtOnce) {
  // No ATTITUDE ever (a link that is down, an autopilot that does not stream it): every frame at
  // once, and every pair exactly as with compensation off.
  Flight& f = flight();
  SessionSettings off = defaults();
  off.attitude.mode = AttitudeSettings::Mode::off;
  Recorder rec_off, rec_mav;
  FlightSession with_off = makeSession(off, true, rec_off);
  FlightSession with_mav = makeSession(autopilotMode(), true, rec_mav);
  for (std::size_t k = 0; k < 12; ++k) {
    with_off.onDownFrame(f.down(k));
    with_mav.onDownFrame(f.down(k));
    ASSERT_EQ(rec_mav.order.size(), k + 1) << "not held";
  }
  ASSERT_EQ(rec_mav.altitudes.size(), rec_off.altitudes.size());
  int valid = 0;
  for (std::size_t k = 0; k < rec_off.altitudes.size(); ++k) {
    EXPECT_EQ(rec_mav.altitudes[k].valid, rec_off.altitudes[k].valid) << k;
    if (!rec_off.altitudes[k].valid) continue;
    ++valid;
    EXPECT_EQ(rec_mav.altitudes[k].altitude_m, rec_off.altitudes[k].altitude_m) << k;
    EXPECT_FALSE(rec_mav.altitudes[k].attitude_known);
  }
  EXPECT_GE(valid, 10);
}

TEST(FlightSession, AutopilotModeHoldsAFrameForTheSampleAfterItsSecondField) {
  // ATTITUDE at 50 Hz (level), each given as soon as it was measured, merged with the frames.
  Flight& f = flight();
  Recorder rec;
  FlightSession session = makeSession(autopilotMode(), false, rec);
  ASSERT_TRUE(session.holdsDownFrames());
  double next_sample_s = kStart_s - 0.5;
  const auto samplesBefore = [&](double utc_s) {
    for (; next_sample_s < utc_s; next_sample_s += 0.02) {
      const std::size_t before = rec.order.size();
      session.onAutopilotAttitude({next_sample_s, 0.0, 0.0, 0.0});
      for (std::size_t k = before; k < rec.order.size(); ++k) {
        // Released by the first sample at or after the frame's second field, not before.
        const std::size_t frame = static_cast<std::size_t>(std::stoi(rec.order[k].substr(1)));
        const double t1 = f.downUtc(frame) + session.attitudeLag();
        EXPECT_GE(next_sample_s, t1) << rec.order[k];
        EXPECT_LT(next_sample_s - 0.02, t1) << rec.order[k];
      }
    }
  };
  for (std::size_t k = 0; k < 10; ++k) {
    samplesBefore(f.downUtc(k));
    session.onDownFrame(f.down(k));
    EXPECT_EQ(rec.order.size(), k) << "held until the sample after its second field";
  }
  samplesBefore(f.downUtc(9) + 0.03);  // the last sample is after frame 9's second field
  ASSERT_EQ(rec.order.size(), 10U);
  for (std::size_t k = 1; k < 10; ++k) {
    EXPECT_TRUE(rec.altitudes[k].valid) << k;
    EXPECT_TRUE(rec.altitudes[k].attitude_known) << "the autopilot's roll and pitch entered the geometry";
    EXPECT_EQ(rec.altitudes[k].roll_rate_deg_s, 0.0);
  }
  // The stream stops: a frame waits at most kMaxAutopilotHold_s on the clock, and once the newest
  // sample is kAutopilotStale_s old not at all.
  session.onDownFrame(f.down(10));
  EXPECT_EQ(rec.order.size(), 10U);
  session.expire(f.downUtc(10) + session.attitudeLag() + kMaxAutopilotHold_s);
  EXPECT_EQ(rec.order.size(), 11U);
  EXPECT_FALSE(rec.altitudes.back().attitude_known) << "measured as with compensation off";
  session.onDownFrame(f.down(18));  // the newest sample 0.29 s before its second field
  EXPECT_EQ(rec.order.size(), 12U);
}

/// A session that has measured the first `frames` downward frames of the level flight (no
/// forward camera), with its last valid altitude.
struct Measured {
  Recorder rec;
  FlightSession session;
  double altitude_utc_s = core::kNaN;
  explicit Measured(int frames) : session(makeSession(defaults(), false, rec)) {
    for (int k = 0; k < frames; ++k) session.onDownFrame(flight().down(static_cast<std::size_t>(k)));
    for (const auto& s : rec.altitudes) {
      if (s.valid) altitude_utc_s = s.utc_s;
    }
    session.onGpsLink({true, "fix"});
  }
};

TEST(FlightSession, AutoIsRefusedWithTheReasonUntilEveryPreconditionHolds) {
  Measured m(20);
  ASSERT_TRUE(std::isfinite(m.altitude_utc_s)) << "the flight must give altitudes";
  const double t = m.altitude_utc_s;
  struct Row {
    bool dac_ok;
    GpsLink gps;
    double request_utc_s;
    const char* reason;  ///< "" = accepted
  };
  const Row rows[] = {
      {false, {true, "fix"}, t, "no D/A outputs (/dev/comedi0: no such device)"},
      {true, {false, "lost"}, t, "no GPS fix (gps lost)"},
      {true, {false, "no fix"}, t, "no GPS fix (gps no fix)"},
      {false, {false, "lost"}, t, "no D/A outputs (/dev/comedi0: no such device)"},
      {true, {true, "fix"}, t + 0.6, "no valid altitude"},
      {true, {true, "fix"}, t + 0.5, ""},
      {true, {true, "fix"}, t, ""},
  };
  for (const Row& r : rows) {
    m.session.onGpsLink(r.gps);
    const control::ModeChange c =
        m.session.requestMode(control::Mode::automatic, r.request_utc_s, r.dac_ok, "/dev/comedi0: no such device");
    EXPECT_EQ(c.accepted, std::string(r.reason).empty()) << r.reason;
    EXPECT_EQ(c.reason, r.reason);
    EXPECT_EQ(m.session.mode(), c.accepted ? control::Mode::automatic : control::Mode::manual);
    m.session.requestMode(control::Mode::manual, r.request_utc_s, true, "");
  }
}

TEST(FlightSession, AutoRefusalNamesWhyTheLastPairHadNoAltitude) {
  Recorder rec;
  FlightSession session = makeSession(defaults(), false, rec);
  session.onGpsLink({true, "fix"});
  session.onDownFrame(flight().down(0));
  const control::ModeChange c = session.requestMode(control::Mode::automatic, flight().down(0).utc_s, true, "csv");
  EXPECT_FALSE(c.accepted);
  EXPECT_EQ(c.reason, "no valid altitude (first frame)");
}

TEST(FlightSession, FailsafesHoldEachOutputNeutralPastHalfASecond) {
  Measured m(20);
  const double t = m.altitude_utc_s;
  ASSERT_TRUE(m.session.requestMode(control::Mode::automatic, t, true, "csv").accepted);
  const double altitude_m = m.session.state().input.altitude_m;
  struct Row {
    double age_s;
    bool pitch_failsafe;
  };
  for (const Row r : {Row{0.0, false}, Row{0.25, false}, Row{0.5, false}, Row{0.5001, true}, Row{3.0, true}}) {
    const control::ControlOutput out = m.session.tick(t + r.age_s);
    EXPECT_EQ(out.pitch_failsafe, r.pitch_failsafe) << r.age_s;
    EXPECT_EQ(out.pitch_v, r.pitch_failsafe ? control::kNeutral_v
                                            : control::pitchVoltage(altitude_m, defaults().control.pitch))
        << r.age_s;
    // No forward camera: no roll at all, so the roll output is always held neutral in AUTO.
    EXPECT_TRUE(out.roll_failsafe);
    EXPECT_EQ(out.roll_v, control::kNeutral_v);
  }
}

TEST(FlightSession, RollFollowsTheSkylineAndFailsSafeHalfASecondAfterIt) {
  Recorder rec;
  FlightSession session = makeSession(defaults(), true, rec);
  feedMerged(session, 0, 10);
  double roll_utc = core::kNaN;
  for (const auto& k : rec.skylines) {
    if (k.result.valid) roll_utc = k.field_utc_s;
  }
  ASSERT_TRUE(std::isfinite(roll_utc)) << "the line scene's skyline must be found";
  session.assumeAuto();
  EXPECT_FALSE(session.tick(roll_utc + 0.5).roll_failsafe);
  EXPECT_TRUE(session.tick(roll_utc + 0.5001).roll_failsafe);
}

TEST(FlightSession, ManualIsAcceptedFromAnyStateAndNeutralisesBothOutputs) {
  Measured m(20);
  const double t = m.altitude_utc_s;
  struct Row {
    bool dac_ok;
    GpsLink gps;
    double utc_s;
  };
  for (const Row& r : {Row{true, {true, "fix"}, t}, Row{false, {true, "fix"}, t + 0.1},
                       Row{true, {false, "lost"}, t + 0.2}, Row{false, {false, "silent"}, t + 5.0}}) {
    m.session.assumeAuto();
    m.session.onGpsLink(r.gps);
    const control::ModeChange c = m.session.requestMode(control::Mode::manual, r.utc_s, r.dac_ok, "x");
    EXPECT_TRUE(c.accepted);
    EXPECT_TRUE(c.reason.empty());
    const control::ControlOutput out = m.session.tick(r.utc_s);
    EXPECT_EQ(out.mode, control::Mode::manual);
    EXPECT_EQ(out.pitch_v, control::kNeutral_v);
    EXPECT_EQ(out.roll_v, control::kNeutral_v);
  }
}

// A GPS that stops giving fixes in AUTO (gpsd killed, a silent receiver, one without a position)
// ends AUTO; when it comes back the outputs stay neutral in MANUAL until the operator asks again.
TEST(FlightSession, ALostGpsFixEndsAutoAndTheGpsReturningDoesNotResumeIt) {
  struct Row {
    GpsLink gps;
    bool ends_auto;
  };
  const Row rows[] = {
      {{true, "fix", true}, false},
      {{false, "lost", false}, true},
      {{false, "silent", false}, true},
      {{false, "no fix", true}, true},
      {{true, "fix", false}, true},  // a fix, but the link has stopped reporting
  };
  for (const Row& r : rows) {
    SCOPED_TRACE(r.gps.state);
    Measured m(20);
    const double t = m.altitude_utc_s;
    ASSERT_TRUE(m.session.requestMode(control::Mode::automatic, t, true, "csv").accepted);
    EXPECT_EQ(m.session.onGpsLink(r.gps), r.ends_auto);
    EXPECT_EQ(m.session.mode(), r.ends_auto ? control::Mode::manual : control::Mode::automatic);
    // The GPS back, the altitude still fresh: AUTO only if it never ended.
    EXPECT_FALSE(m.session.onGpsLink({true, "fix", true}));
    const control::ControlOutput out = m.session.tick(t + 0.1);
    EXPECT_EQ(out.mode, r.ends_auto ? control::Mode::manual : control::Mode::automatic);
    if (r.ends_auto) {
      EXPECT_EQ(out.pitch_v, control::kNeutral_v);
      EXPECT_EQ(out.roll_v, control::kNeutral_v);
      EXPECT_TRUE(m.session.requestMode(control::Mode::automatic, t + 0.1, true, "csv").accepted);  // the operator
    }
  }
}

/// The level flight with the forward view blank (fog, a covered lens) from 1.2 s on.
std::vector<altitude::AltitudeSample> flySkylineLost(const SessionSettings& settings, double lost_utc) {
  Flight& f = flight();
  Recorder rec;
  FlightSession session = makeSession(settings, true, rec);
  const cv::Mat blank(480, 640, CV_8UC3, cv::Scalar::all(128));
  std::size_t d = 0, k = 0;
  while (d < f.downCount() || k < f.forwardCount()) {
    if (k < f.forwardCount() && (d >= f.downCount() || f.forwardUtc(k) < f.downUtc(d))) {
      const double utc = f.forwardUtc(k);
      // Past the loss the frame is blank: not rendered at all.
      session.onForwardFrame(utc >= lost_utc ? core::Frame{utc, static_cast<int>(k), blank} : f.forward(k));
      ++k;
    } else {
      session.onDownFrame(f.down(d++));
    }
  }
  session.finish();
  return rec.altitudes;
}

TEST(FlightSession, WithholdPolicyGivesNoAltitudeRightAfterTheSkylineIsLost) {
  // down.without_skyline: withhold (the rule before issue 13): a rotation taken for translation
  // would be a wrong altitude, so the pairs just after the loss are withheld; once the skyline
  // has been gone for long, pairs are measured as level. The pair whose second field is within
  // a frame of the last fix is extrapolated from the fixes before (max_lead_s), not blind.
  SessionSettings withhold = defaults();
  withhold.attitude.without_skyline = AttitudeSettings::WithoutSkyline::withhold;
  const double lost_utc = kStart_s + 1.2;
  int withheld = 0, level_after = 0, valid_before = 0, led = 0;
  for (const auto& s : flySkylineLost(withhold, lost_utc)) {
    if (s.utc_s < kStart_s + 0.3) continue;  // the first pairs wait for the skyline to confirm
    if (s.utc_s < lost_utc - 0.2) {
      valid_before += s.valid && s.attitude_known;
    } else if (s.utc_s > lost_utc && s.utc_s < lost_utc + withhold.attitude.smoothing.max_lead_s && s.attitude_known) {
      EXPECT_TRUE(s.valid) << s.reason;
      ++led;
    } else if (s.utc_s > lost_utc && s.utc_s < lost_utc + 0.5) {
      EXPECT_FALSE(s.valid) << s.utc_s - lost_utc;
      EXPECT_EQ(s.reason, "no skyline attitude for the pair") << s.utc_s - lost_utc;
      ++withheld;
    } else if (s.utc_s > lost_utc + 1.0) {
      EXPECT_TRUE(s.valid) << s.reason;
      EXPECT_FALSE(s.attitude_known);
      ++level_after;
    }
  }
  EXPECT_GT(valid_before, 15);
  EXPECT_LE(led, 1);
  EXPECT_GT(withheld, 10);
  EXPECT_GT(level_after, 5);
}

TEST(FlightSession, ByDefaultPairsWithoutSkylineAreMeasuredAsLevelNotWithheld) {
  // The altitude never pays for the forward camera (issue 13): every pair after the loss has an
  // altitude, flagged as measured without the skyline's attitude.
  const double lost_utc = kStart_s + 1.2;
  int before = 0, after = 0;
  for (const auto& s : flySkylineLost(defaults(), lost_utc)) {
    if (s.utc_s < kStart_s + 0.3) continue;
    EXPECT_TRUE(s.valid) << s.utc_s - lost_utc << ": " << s.reason;
    if (s.utc_s < lost_utc - 0.1) {
      before += s.attitude_known;
    } else if (s.utc_s > lost_utc + 0.1) {
      EXPECT_FALSE(s.attitude_known) << s.utc_s - lost_utc;
      ++after;
    }
  }
  EXPECT_GT(before, 20) << "the skyline's attitude entered the pairs before the loss";
  EXPECT_GT(after, 30);
}

TEST(FlightSession, LiveFixesGiveTheSpeedAndALostLinkStopsTheAltitudeAtOnce) {
  // Live: no log ahead, the fixes come one by one; the speed model follows them. A gpsd that is
  // lost (or silent) makes the speed unknown at once: the last fixes are not current.
  Flight& f = flight();
  Recorder rec;
  FlightSession session(defaults(), false, gps::GroundSpeedEstimator({}, defaults().speed), {});
  session.setListener(&rec);
  session.onGpsLink({true, "fix", true});
  std::size_t next_fix = 0;
  auto feedUpTo = [&](std::size_t frame) {
    // Fixes reach the session up to the frame's time, as from a receiver.
    while (next_fix < f.fixes().size() && f.fixes()[next_fix].utc_s <= f.downUtc(frame)) {
      session.onGpsFix(f.fixes()[next_fix++]);
    }
    session.onDownFrame(f.down(frame));
  };
  for (std::size_t k = 0; k < 12; ++k) feedUpTo(k);
  ASSERT_TRUE(rec.altitudes.back().valid) << rec.altitudes.back().reason;
  EXPECT_GT(session.state().gps_fixes, 0U);
  session.onGpsLink({false, "lost", false});
  feedUpTo(12);
  EXPECT_FALSE(rec.altitudes.back().valid);
  EXPECT_EQ(rec.altitudes.back().reason.rfind("gps", 0), 0U) << rec.altitudes.back().reason;
  EXPECT_EQ(session.requestMode(control::Mode::automatic, f.downUtc(12), true, "csv").reason, "no GPS fix (gps lost)");
  session.onGpsLink({true, "fix", true});
  feedUpTo(13);
  EXPECT_TRUE(rec.altitudes.back().valid) << rec.altitudes.back().reason;
}

TEST(FlightSession, TheLiveSpeedModelGivesReplaysSpeedsOnAFlightLongerThanItsHistory) {
  // 200 s of 10 Hz fixes, one by one, with the link lost for 5 s at 150 s (the fixes still come):
  // at every fix the pipeline's speed at the newest fixes is, bit for bit, what the whole log
  // gives, although the session holds only the last kGpsHistory_s of fixes.
  std::vector<core::GpsFix> fixes;
  for (int k = 0; k <= 2000; ++k) {
    core::GpsFix fix;
    fix.utc_s = kStart_s + 0.1 * k;
    fix.has_position = true;
    fix.quality = 1;
    // 15 m/s north-east with a metre of deterministic scatter; the receiver's speed and course.
    const double d_m = 1.5 * k;
    fix.lat_deg = 48.2 + (d_m * 0.7071 + std::sin(1.7 * k)) / 111200.0;
    fix.lon_deg = 8.4 + (d_m * 0.7071 + std::cos(2.3 * k)) / 74100.0;
    fix.speed_mps = 15.0 + 0.05 * std::sin(0.9 * k);
    fix.course_deg = 45.0 + 0.5 * std::cos(1.3 * k);
    fixes.push_back(fix);
  }
  const gps::GroundSpeedEstimator replay(fixes, defaults().speed);
  FlightSession session(defaults(), false, gps::GroundSpeedEstimator({}, defaults().speed), {});
  session.onGpsLink({true, "fix", true});
  for (std::size_t k = 0; k < fixes.size(); ++k) {
    const double t = fixes[k].utc_s;
    const bool lost = t >= kStart_s + 150.0 && t < kStart_s + 155.0;
    if (t == kStart_s + 150.0) session.onGpsLink({false, "lost", false});
    if (t == kStart_s + 155.0) session.onGpsLink({true, "fix", true});
    session.onGpsFix(fixes[k]);
    const gps::GroundSpeedEstimator& live = session.downward().speed();
    for (const double at : {t - 0.05, t, t + 0.05}) {
      const gps::SpeedSample a = live.speedAt(at);
      if (lost) {
        ASSERT_FALSE(a.valid) << k;
        continue;
      }
      const gps::SpeedSample b = replay.speedAt(at);
      ASSERT_EQ(a.valid, b.valid) << k;
      // After the newest fix the live model holds it, the whole log interpolates to the next.
      if (a.valid && at <= t) {
        ASSERT_EQ(a.speed_mps, b.speed_mps) << k;
        ASSERT_EQ(a.course_deg, b.course_deg) << k;
      }
    }
    ASSERT_EQ(session.state().gps_fixes, std::min<std::size_t>(k + 1, 1201)) << k;
  }
  EXPECT_TRUE(session.downward().speed().speedAt(fixes.back().utc_s).valid);
}

}  // namespace
}  // namespace monoalt::session
