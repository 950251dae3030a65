// Anchors the core library (mostly header-only value types) and pins the unit constants: each
// has the very double of the literals and expressions it replaced, so no result moved.
#include "monoalt/core/units.hpp"

#include "monoalt/core/gps_fix.hpp"
#include "monoalt/core/time.hpp"

namespace monoalt::core {
static_assert(daysFromCivil(1970, 1, 1) == 0);
static_assert(daysFromCivil(2000, 3, 1) == 11017);

static_assert(kPi == 3.14159265358979323846);
static_assert(kDegToRad == 3.14159265358979323846 / 180.0);
static_assert(kRadToDeg == 180.0 / 3.14159265358979323846);
}  // namespace monoalt::core
