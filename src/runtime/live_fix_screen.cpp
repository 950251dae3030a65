#include "monoalt/runtime/live_fix_screen.hpp"

#include <utility>

#include "monoalt/core/time.hpp"

namespace monoalt::runtime {
namespace {

struct KindText {
  const char* name;
  const char* keys;
};

KindText kindText(gps::Implausible kind) {
  switch (kind) {
    case gps::Implausible::speed: return {"speed", "gps.max_speed_mps"};
    case gps::Implausible::acceleration: return {"acceleration", "gps.max_accel_mps2"};
    case gps::Implausible::position_jump: break;
  }
  return {"position jump", "gps.max_speed_mps, gps.jump_margin_m"};
}

}  // namespace

LiveFixScreen::LiveFixScreen(const gps::PlausibilityParams& params, std::function<void(const std::string&)> warn)
    : screen_(params), warn_(std::move(warn)) {}

std::vector<core::GpsFix> LiveFixScreen::plausible(const std::vector<core::GpsFix>& fixes, double now_s) {
  std::vector<core::GpsFix> out;
  out.reserve(fixes.size());
  for (const core::GpsFix& f : fixes) {
    const std::optional<gps::Implausibility> bad = screen_.screen(f);
    if (!bad) {
      out.push_back(f);
      continue;
    }
    const auto k = static_cast<std::size_t>(bad->kind);
    const std::size_t count = screen_.rejected(bad->kind);
    const bool first = warned_count_[k] == 0;
    if (!first && now_s - warned_at_s_[k] < kRepeatS) continue;
    const KindText t = kindText(bad->kind);
    warn_("gps: fix at " + core::isoUtc(f.utc_s) + " rejected as implausible " + t.name + ": " + bad->what + " (" +
          t.keys + ")" + (first ? "" : "; " + std::to_string(count) + " rejected so far"));
    warned_count_[k] = count;
    warned_at_s_[k] = now_s;
  }
  return out;
}

}  // namespace monoalt::runtime
