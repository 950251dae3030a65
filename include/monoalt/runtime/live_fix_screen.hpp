// gpsd's live reports screened as replay screens a log's epochs (issue 14): a fix no small
// fixed-wing can fly never reaches the ground speed, and the operator is told, once per kind.
#pragma once

#include <array>
#include <functional>
#include <string>
#include <vector>

#include "monoalt/core/gps_fix.hpp"
#include "monoalt/gps/nmea.hpp"

namespace monoalt::runtime {

class LiveFixScreen {
public:
  /// `warn` receives each warning, one line.
  LiveFixScreen(const gps::PlausibilityParams& params, std::function<void(const std::string&)> warn);

  /// The plausible ones of `fixes`, in order. The first implausible fix of each kind is warned
  /// about at once (its time, what is wrong, the setting); later ones of that kind at most once
  /// per `kRepeatS` of `now_s`, with the count so far.
  std::vector<core::GpsFix> plausible(const std::vector<core::GpsFix>& fixes, double now_s);
  [[nodiscard]] std::size_t rejected(gps::Implausible kind) const { return screen_.rejected(kind); }

  static constexpr double kRepeatS = 10.0;

private:
  gps::PlausibilityScreen screen_;
  std::function<void(const std::string&)> warn_;
  std::array<std::size_t, gps::kImplausibleKinds> warned_count_{};
  std::array<double, gps::kImplausibleKinds> warned_at_s_{};
};

}  // namespace monoalt::runtime
