// The daemon's GPS thread: fixes into the session, the link's alarms, and a playback clock led by a live GPS.
#include <algorithm>
#include <chrono>
#include <thread>

#include "daemon_impl.hpp"
#include "monoalt/core/time.hpp"
#include "monoalt/runtime/live_fix_screen.hpp"

namespace monoalt::runtime {

/// An NMEA log plays on the session clock, so its fixes and the frames share one time line.
gpsd::LogClock Daemon::Impl::sessionClock() const {
  return {[this] { return now(); },
          [](double s) { std::this_thread::sleep_for(std::chrono::duration<double>(std::max(0.0, s))); }};
}

/// --from-bundle with a live gpsd (gpsfake): the frames play against the fixes' times.
/// A live GPS whose time is not the recording's (a log a day off) before the playback started:
/// the frames cannot follow it. One line with both spans, and the cameras' alarms say why
/// nothing plays.
void Daemon::Impl::warnGpsOutsideFrames(double fix_utc_s) {
  std::string why = timeOverlapProblem({fix_utc_s, fix_utc_s}, played_frames);
  if (why.empty()) {  // within the frames' span but before the recording's lead-in ends
    why = "the GPS's time (" + core::isoUtc(fix_utc_s) + ") is not within the bundle's frames";
  }
  spdlog::warn("playback: {} ({}): the playback does not follow it", why, gps_source->describe());
  for (StreamState* st : {&down, &forward}) {
    if (!st->enabled || st->config.kind != capture::SourceKind::file) continue;
    alarms.raise(st->name + " camera", "playback waits for a GPS fix within the frames' time: " + why, now());
  }
}

void Daemon::Impl::followGps(const std::vector<core::GpsFix>& fixes, bool& warned_outside) {
  for (const core::GpsFix& f : fixes) {
    const double before = playback->nowUtc();
    switch (playback->follow(f.utc_s)) {
      case capture::PlaybackClock::Followed::started:
        spdlog::info(
            "playback: started by the GPS's first fix (utc {:.3f}); the frames play from utc {:.3f} against "
            "the fix times",
            f.utc_s, playback->nowUtc());
        break;
      case capture::PlaybackClock::Followed::stepped:
        if (f.utc_s - before > capture::PlaybackClock::kPassOver_s) {
          spdlog::warn(
              "playback: the GPS is {:.3f} s ahead of the frames: stepped to utc {:.3f}, frames between "
              "passed over",
              f.utc_s - before, f.utc_s);
        }
        break;
      case capture::PlaybackClock::Followed::outside:
        // Before the start, nothing can play; after it (the GPS goes on past the last frame, or
        // jumps off the recording) the clock just stops following.
        if (!warned_outside && !playback->started()) {
          warnGpsOutsideFrames(f.utc_s);
        } else if (!warned_outside) {
          spdlog::warn(
              "playback: the GPS's time ({}) is not within the bundle's frames: the playback does not "
              "follow it",
              core::isoUtc(f.utc_s));
        }
        warned_outside = true;
        break;
      default:
        break;
    }
  }
}

void Daemon::Impl::gpsLoop(const std::stop_token& stop) {
  auto last_fix = Clock::now();
  LiveFixScreen screen(settings().gps_plausibility, [](const std::string& w) { spdlog::warn("{}", w); });
  bool warned_outside = false;
  while (!stop.stop_requested()) {
    const gpsd::GpsPoll p = gps_source->poll(0.05);
    if (playback && gps_leads_playback) followGps(p.fixes, warned_outside);
    if (recorder) {
      for (const auto& s : p.nmea) recorder->pushNmea(s);
    }
    const double t = now();
    if (!p.fixes.empty()) last_fix = Clock::now();
    // Silence (a quiet receiver, the end of a log) or a lost gpsd: the fixes stop, so the speed
    // goes stale (SPEC section 3).
    const bool silent = p.connected && seconds(Clock::now() - last_fix) > settings().speed.max_age_s;
    session::GpsLink link;
    {
      std::lock_guard lock(mutex);
      for (const auto& f : screen.plausible(p.fixes, t)) session->onGpsFix(f);
      link = session->state().gps;
      if (!p.connected || silent) {
        link = {false, p.connected ? "silent" : "lost", false};
      } else if (!p.fixes.empty()) {
        const bool position = p.fixes.back().has_position;
        link = {position, position ? "fix" : "no fix", true};
      }
      if (session->onGpsLink(link)) {
        spdlog::warn("mode MANUAL (GPS {}): AUTO needs the operator again once the GPS is back", link.state);
        new_result = true;
        wake.notify_all();
      }
    }
    if (!p.warning.empty()) spdlog::warn("{}", p.warning);
    if (!p.error.empty()) alarms.raise("gps", p.error + "; reconnecting", t);
    if (silent) {
      alarms.raise("gps",
                   "no report from " + gps_source->describe() + " for more than " + fmt3(settings().speed.max_age_s) +
                       " s (gps.max_age_s): no altitude",
                   t);
    } else if (p.connected && !p.fixes.empty()) {
      alarms.clear("gps", t);
      if (link.has_fix) {
        alarms.clear("gps fix", t);
      } else {
        alarms.raise("gps fix", "receiver reports no position fix", t);
      }
    }
  }
}

}  // namespace monoalt::runtime
