// gpsd client over libgps (gps_open, gps_stream WATCH_JSON|WATCH_NMEA, gps_waiting, gps_read).
#include "monoalt/gpsd/gpsd_client.hpp"

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <optional>
#include <string_view>
#include <thread>

#include <gps.h>

#include "monoalt/core/time.hpp"
#include "monoalt/gps/nmea.hpp"

namespace monoalt::gpsd {
namespace {

double finiteOr(double v) { return std::isfinite(v) ? v : core::kNaN; }

// gpsd's fix status to the GGA quality indicator the NMEA reader stores.
int ggaQuality(int mode, int status) {
  if (mode < MODE_2D) return 0;
  switch (status) {
    case STATUS_DGPS_FIX: return 2;
    case STATUS_PPS_FIX: return 3;
    case STATUS_RTK_FIX: return 4;
    case STATUS_RTK_FLT: return 5;
    case STATUS_DR:
    case STATUS_GNSSDR: return 6;
    case STATUS_SIM: return 8;
    default: return 1;
  }
}

core::GpsFix toFix(const gps_data_t& d) {
  core::GpsFix f;
  f.utc_s = static_cast<double>(d.fix.time.tv_sec) + 1e-9 * static_cast<double>(d.fix.time.tv_nsec);
  // gpsd's JSON carries milliseconds; round off the float noise of its parse.
  f.utc_s = std::round(f.utc_s * 1e3) / 1e3;
  f.has_position = d.fix.mode >= MODE_2D && std::isfinite(d.fix.latitude) && std::isfinite(d.fix.longitude);
  if (f.has_position) {
    f.lat_deg = d.fix.latitude;
    f.lon_deg = d.fix.longitude;
  }
  f.alt_msl_m = d.fix.mode >= MODE_3D ? finiteOr(d.fix.altMSL) : core::kNaN;
  f.speed_mps = finiteOr(d.fix.speed);
  f.course_deg = finiteOr(d.fix.track);
  f.quality = ggaQuality(d.fix.mode, d.fix.status);
  f.satellites = d.satellites_used;
  f.hdop = d.dop.hdop > 0.0 ? finiteOr(d.dop.hdop) : core::kNaN;
  return f;
}

/// A GGA or GLL sentence (any talker), the ones that carry a time of day but no date.
bool undatedTimeSentence(std::string_view s) {
  return s.size() > 7 && s[0] == '$' && (s.substr(3, 4) == "GGA," || s.substr(3, 4) == "GLL,");
}

double systemUtc() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

}  // namespace

void mergeFix(std::vector<core::GpsFix>& history, const core::GpsFix& fix) {
  if (!history.empty() && history.back().utc_s == fix.utc_s) {
    history.back() = fix;
  } else {
    history.push_back(fix);
  }
}

struct GpsdClient::Impl {
  GpsdParams p;
  gps_data_t data{};
  bool open = false;
  /// The UTC of the last GGA/GLL, dated by the reference clock (NaN: none valid yet).
  double undated_utc_s = core::kNaN;
  /// Undated reports on this connection: until a whole epoch has passed without a dated one the
  /// receiver may still send its RMC (gpsd dates the epoch then); the undated one waits here.
  bool seen_dated = false;
  bool undated_stream = false;
  std::optional<core::GpsFix> pending;
  bool warned_undated = false;
  std::chrono::steady_clock::time_point next_attempt{};
  std::string where() const { return "gpsd " + p.host + ":" + std::to_string(p.port); }

  /// `polite`: tell gpsd we leave (not on a connection already lost: the write would fail).
  void close(bool polite = true) {
    if (open) {
      if (polite) gps_stream(&data, WATCH_DISABLE, nullptr);
      gps_close(&data);
    }
    open = false;
  }

  /// Dates a GGA/GLL's time of day as replay dates a log without a date: parseNmea, on the day
  /// nearest the reference clock.
  void noteTimeOfDay(const std::string& sentence) {
    gps::NmeaParams params;
    params.frames_utc_s = p.reference_utc_s ? p.reference_utc_s() : systemUtc();
    const gps::NmeaLog one = gps::parseNmea(sentence + "\n", params);
    undated_utc_s = one.fixes.empty() ? core::kNaN : one.fixes.back().utc_s;
  }

  /// A TPV without a time (gpsd has no date): from a receiver that sends dates, the epoch's GGA
  /// before its RMC (gpsd dates the RMC's report: this one is dropped). From one that sends none
  /// (a whole epoch passed undated), its fix at the last GGA/GLL's time dated by the reference
  /// clock, with a warning the first time. None without a valid GGA/GLL time.
  void undated(GpsPoll& out) {
    if (seen_dated || !std::isfinite(undated_utc_s)) return;
    core::GpsFix f = toFix(data);
    f.utc_s = undated_utc_s;
    if (!undated_stream && pending && pending->utc_s != f.utc_s) {
      undated_stream = true;
      out.fixes.push_back(*pending);
      if (!warned_undated) {
        warned_undated = true;
        out.warning = where() + ": reports without a date (GGA without RMC or ZDA): each dated by its GGA time of " +
                      "day on the day nearest the session clock (" + core::isoUtc(pending->utc_s) + ")";
      }
    }
    pending.reset();
    if (undated_stream) {
      out.fixes.push_back(f);
    } else {
      pending = f;
    }
  }

  std::string connect() {
    const auto now = std::chrono::steady_clock::now();
    if (now < next_attempt) return {};
    next_attempt = now + std::chrono::milliseconds(static_cast<long>(p.reconnect_s * 1000.0));
    const std::string port = std::to_string(p.port);
    if (gps_open(p.host.c_str(), port.c_str(), &data) != 0) {
      return where() + ": cannot connect: " + gps_errstr(errno);
    }
    open = true;
    seen_dated = undated_stream = false;
    pending.reset();
    if (gps_stream(&data, WATCH_ENABLE | WATCH_JSON | WATCH_NMEA, nullptr) != 0) {
      close();
      return where() + ": WATCH refused: " + gps_errstr(errno);
    }
    return {};
  }
};

GpsdClient::GpsdClient(GpsdParams params) : impl_(std::make_unique<Impl>()) { impl_->p = std::move(params); }

GpsdClient::~GpsdClient() { impl_->close(); }

bool GpsdClient::connected() const { return impl_->open; }

std::string GpsdClient::describe() const { return "gpsd://" + impl_->p.host + ":" + std::to_string(impl_->p.port); }

GpsPoll GpsdClient::poll(double timeout_s) {
  Impl& m = *impl_;
  GpsPoll out;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::microseconds(static_cast<long>(timeout_s * 1e6));
  if (!m.open) {
    out.error = m.connect();
    if (!m.open) {
      std::this_thread::sleep_until(std::min(deadline, m.next_attempt));
      return out;
    }
  }
  char message[4096];
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::microseconds>(deadline - std::chrono::steady_clock::now());
    // Drain what is buffered, then wait for more until the deadline.
    if (!gps_waiting(&m.data, static_cast<int>(std::max<long>(0, left.count())))) {
      if (std::chrono::steady_clock::now() >= deadline) break;
      continue;
    }
    message[0] = '\0';
    const int r = gps_read(&m.data, message, sizeof message);
    if (r < 0) {
      out.error = m.where() + ": connection lost (gpsd stopped?)";
      m.close(false);
      break;
    }
    std::string text(message);
    while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
    if (!text.empty() && text.front() == '$') {
      // Only while no dated report has come: a receiver that sends RMC is dated by gpsd.
      if (!m.seen_dated && undatedTimeSentence(text)) m.noteTimeOfDay(text);
      out.nmea.push_back(text);
    }
    if ((m.data.set & MODE_SET) && text.rfind("{\"class\":\"TPV\"", 0) == 0) {
      if (m.data.set & TIME_SET) {
        m.seen_dated = true;
        m.undated_stream = false;
        m.pending.reset();
        out.fixes.push_back(toFix(m.data));
      } else {
        m.undated(out);
      }
    }
    if (std::chrono::steady_clock::now() >= deadline) break;
  }
  out.connected = m.open;
  return out;
}

}  // namespace monoalt::gpsd
