// Anchors the core library; core is mostly header-only value types.
#include "monoalt/core/gps_fix.hpp"
#include "monoalt/core/time.hpp"

namespace monoalt::core {
static_assert(daysFromCivil(1970, 1, 1) == 0);
static_assert(daysFromCivil(2000, 3, 1) == 11017);
}  // namespace monoalt::core
