// GpsFix: one GNSS epoch as the NMEA reader (replay) or the gpsd client (live) delivers it.
#pragma once

#include <limits>

namespace monoalt::core {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// One receiver epoch. Fields that the receiver did not report are NaN.
struct GpsFix {
  double utc_s = kNaN;        ///< UTC seconds since 1970-01-01
  bool has_position = false;  ///< lat/lon valid (GGA quality > 0 or RMC status A)
  double lat_deg = kNaN;
  double lon_deg = kNaN;
  double alt_msl_m = kNaN;     ///< GGA altitude above mean sea level
  double speed_mps = kNaN;     ///< receiver speed over ground (RMC/VTG)
  double course_deg = kNaN;    ///< receiver course over ground, true, [0, 360)
  int quality = 0;             ///< GGA fix quality (0 = none)
  int satellites = 0;          ///< GGA satellites used
  double hdop = kNaN;
};

}  // namespace monoalt::core
