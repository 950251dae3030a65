// Strict NMEA 0183 reader: GGA, RMC, GLL, VTG and ZDA from any talker, grouped into one GpsFix per epoch.
#pragma once

#include <array>
#include <cstddef>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "monoalt/core/gps_fix.hpp"

namespace monoalt::gps {

/// What the reader saw. Every line lands in exactly one of the counters after `lines`.
struct NmeaStats {
  std::size_t lines = 0;          ///< non-empty lines read (comment lines starting with '#' excluded)
  std::size_t comments = 0;       ///< '#' lines (gpsd's test-log headers)
  std::size_t used = 0;           ///< GGA/RMC/GLL/VTG/ZDA sentences decoded and used
  std::size_t other_sentences = 0;///< well-formed sentences of other types (GSA, GSV, ...), ignored
  std::size_t bad_checksum = 0;   ///< checksum present but wrong
  std::size_t missing_checksum = 0;
  std::size_t malformed = 0;      ///< no '$', bad characters, wrong field count, unparsable number
  std::size_t truncated = 0;      ///< line cut short (e.g. '*' with fewer than 2 hex digits)
  std::size_t time_backwards = 0; ///< epochs whose time went back; skipped
  std::size_t implausible = 0;    ///< epochs no small fixed-wing can fly (PlausibilityParams); skipped
  [[nodiscard]] std::size_t rejected() const {
    return bad_checksum + missing_checksum + malformed + truncated + time_backwards;
  }
};

struct NmeaIssue {
  std::size_t line = 0;  ///< 1-based line number in the input
  std::string what;      ///< one line, e.g. "bad checksum (got 4F, computed 4E)"
};

/// What makes an epoch implausible for a small fixed-wing aircraft (issue 14).
enum class Implausible { speed, acceleration, position_jump };
inline constexpr std::size_t kImplausibleKinds = 3;

/// The epochs rejected for one kind: how many, and the first of them, for one warning per kind.
struct ImplausibleEpochs {
  std::size_t count = 0;
  NmeaIssue first;  ///< line 0 when count is 0
};

/// Where the fixes' dates came from.
enum class DateSource {
  sentences,  ///< RMC or ZDA
  frames,     ///< none in the log: the day of NmeaParams::frames_utc_s
  none,       ///< none anywhere: 1970-01-01 (every fix is then far from any frame)
};

struct NmeaLog {
  std::vector<core::GpsFix> fixes;  ///< one per epoch, strictly increasing utc_s
  std::vector<std::size_t> fix_lines;  ///< per fix, the 1-based line of its epoch's first GGA/RMC
  NmeaStats stats;
  std::vector<NmeaIssue> issues;    ///< the first issues (at most max_issues), for error messages
  std::array<ImplausibleEpochs, kImplausibleKinds> implausible;  ///< indexed by Implausible
  DateSource dated_by = DateSource::sentences;
  [[nodiscard]] const ImplausibleEpochs& rejectedFor(Implausible kind) const {
    return implausible[static_cast<std::size_t>(kind)];
  }
};

/// Bounds no small fixed-wing aircraft exceeds. An epoch beyond them is rejected whole: a receiver
/// that reports an absurd speed or position is not trusted for the rest of that epoch either.
/// Each epoch is compared with the last accepted one, so one bad epoch cannot reject the good
/// ones after it: the allowed change grows with the time since the last accepted epoch.
struct PlausibilityParams {
  double max_speed_mps = 60.0;   ///< the receiver's speed over ground
  double max_accel_mps2 = 15.0;  ///< change of the receiver's speed over the time between epochs
  /// A position jump is a move longer than max_speed_mps times the time since the last accepted
  /// position plus this (the receiver's position noise).
  double jump_margin_m = 20.0;
};

/// Why an epoch or a fix was rejected as implausible: its kind, and one line saying by how much.
struct Implausibility {
  Implausible kind = Implausible::speed;
  std::string what;
};

/// Screens fixes one after the other against the last plausible ones, as parseNmea screens a
/// log's epochs: what the daemon applies to gpsd's live reports. Pure.
class PlausibilityScreen {
public:
  explicit PlausibilityScreen(const PlausibilityParams& params = {}) : params_(params) {}
  /// Empty when `fix` is plausible, which then becomes the reference for the next ones; else the
  /// first bound it breaks (the fix is not a reference).
  std::optional<Implausibility> screen(const core::GpsFix& fix);
  /// Fixes rejected so far for `kind`.
  [[nodiscard]] std::size_t rejected(Implausible kind) const { return rejected_[static_cast<std::size_t>(kind)]; }

private:
  PlausibilityParams params_;
  std::optional<core::GpsFix> last_speed_;     // last plausible fix with a speed
  std::optional<core::GpsFix> last_position_;  // and with a position
  std::array<std::size_t, kImplausibleKinds> rejected_{};
};

struct NmeaParams {
  std::size_t max_issues = 20;
  PlausibilityParams plausibility;
  /// The frames' UTC (e.g. the first frame's), for a log with no date at all (GGA only): its
  /// first epoch is dated to the day that puts its time of day nearest this. NaN: 1970-01-01.
  double frames_utc_s = std::numeric_limits<double>::quiet_NaN();
};

/// Parses a whole NMEA log (CRLF or LF). Pure: the caller reads the file.
/// Epochs are keyed by the time of day in GGA/RMC/GLL; VTG joins the current epoch. The date comes
/// from RMC or ZDA (epochs before the first date take it; midnight rollovers are followed). A log
/// with no date at all is dated from params.frames_utc_s, else 1970-01-01. Epochs out of time order
/// or beyond params.plausibility are counted and skipped.
NmeaLog parseNmea(std::string_view text, const NmeaParams& params = {});

/// Validates one sentence ("$GPGGA,...*hh" without line ending). Returns an empty string if the
/// checksum is right, else the reason. Exposed for tests and for the gpsd client's raw stream.
std::string checkSentence(std::string_view sentence);

/// Appends "*hh" to a sentence body that starts with '$' (used by the simulator and tests).
std::string withChecksum(std::string_view body);

}  // namespace monoalt::gps
