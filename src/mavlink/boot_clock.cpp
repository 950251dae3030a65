// BootClock: the sliding minimum of receive - boot time, reset by a reboot.
#include "monoalt/mavlink/boot_clock.hpp"

namespace monoalt::mavlink {

std::optional<double> BootClock::map(std::uint32_t time_boot_ms, double receive_s) {
  const double boot_s = 1e-3 * static_cast<double>(time_boot_ms);
  if (last_boot_s_) {
    if (boot_s < *last_boot_s_ - params_.reboot_step_s) {
      window_.clear();
      ++reboots_;
    } else if (boot_s <= *last_boot_s_) {
      return std::nullopt;
    }
  }
  last_boot_s_ = boot_s;
  const double offset = receive_s - boot_s;
  while (!window_.empty() && window_.back().offset_s >= offset) window_.pop_back();
  window_.push_back({receive_s, offset});
  while (window_.front().receive_s < receive_s - params_.window_s) window_.pop_front();
  return boot_s + window_.front().offset_s;
}

std::optional<double> BootClock::offset_s() const {
  if (window_.empty()) return std::nullopt;
  return window_.front().offset_s;
}

}  // namespace monoalt::mavlink
