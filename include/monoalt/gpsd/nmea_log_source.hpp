// An NMEA log as a GPS source: read once through the strict gps::parseNmea, each epoch handed out
// (its fix and its raw sentences) once its time has come on an injected clock.
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "monoalt/gps/nmea.hpp"
#include "monoalt/gpsd/gps_source.hpp"

namespace monoalt::gpsd {

class NmeaLogSource final : public GpsSource {
public:
  /// Plays the log `text`, called `name` in messages. Throws GpsSourceError "<name>: no usable GPS
  /// fix ..." (with the first rejected line, if any) when it holds no fix; rejected sentences
  /// beside usable ones are skipped, as replay skips them. Fixes at or before the clock's time
  /// come with the first poll. `params`: how the log is read (its plausibility bounds); a log
  /// without any date is dated from the clock's time now, unless params.frames_utc_s says.
  NmeaLogSource(std::string_view text, std::string name, LogClock clock, const gps::NmeaParams& params = {});
  /// Reads the file `path`; GpsSourceError "<path>: cannot read NMEA log" when it cannot.
  static std::unique_ptr<NmeaLogSource> open(const std::string& path, LogClock clock,
                                             const gps::NmeaParams& params = {});

  /// The epochs whose time has come, waiting at most `timeout_s` on the clock for the next one;
  /// after the last epoch, none (the daemon sees the silence as it would gpsd's).
  GpsPoll poll(double timeout_s) override;
  [[nodiscard]] bool connected() const override { return true; }
  [[nodiscard]] std::string describe() const override { return "nmea:" + name_; }
  [[nodiscard]] std::pair<double, double> recordedSpan() const override {
    return {fixes_.front().utc_s, fixes_.back().utc_s};  // never empty: the constructor throws
  }
  [[nodiscard]] const gps::NmeaStats& stats() const { return stats_; }
  [[nodiscard]] std::size_t remaining() const { return fixes_.size() - next_; }

private:
  std::string name_;
  LogClock clock_;
  gps::NmeaStats stats_;
  std::vector<core::GpsFix> fixes_;
  std::vector<std::vector<std::string>> sentences_;  ///< per fix: its epoch's lines, as in the log
  std::size_t next_ = 0;
};

}  // namespace monoalt::gpsd
