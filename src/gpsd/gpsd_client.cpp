// gpsd client over libgps (gps_open, gps_stream WATCH_JSON|WATCH_NMEA, gps_waiting, gps_read).
#include "monoalt/gpsd/gpsd_client.hpp"

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>

#include <gps.h>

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

  std::string connect() {
    const auto now = std::chrono::steady_clock::now();
    if (now < next_attempt) return {};
    next_attempt = now + std::chrono::milliseconds(static_cast<long>(p.reconnect_s * 1000.0));
    const std::string port = std::to_string(p.port);
    if (gps_open(p.host.c_str(), port.c_str(), &data) != 0) {
      return where() + ": cannot connect: " + gps_errstr(errno);
    }
    open = true;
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
    if (!text.empty() && text.front() == '$') out.nmea.push_back(text);
    if ((m.data.set & TIME_SET) && (m.data.set & MODE_SET) && text.rfind("{\"class\":\"TPV\"", 0) == 0) {
      out.fixes.push_back(toFix(m.data));
    }
    if (std::chrono::steady_clock::now() >= deadline) break;
  }
  out.connected = m.open;
  return out;
}

}  // namespace monoalt::gpsd
