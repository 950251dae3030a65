// NMEA epochs: the decoded sentences grouped into one fix per receiver epoch, dated, ordered and checked.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "monoalt/core/time.hpp"
#include "monoalt/gps/nmea.hpp"
#include "nmea_detail.hpp"

namespace monoalt::gps {
namespace {

using detail::formatted;
using detail::kInf;
using detail::Kind;
using detail::kUsPerS;
using detail::Sentence;
using detail::Verdict;

constexpr std::int64_t kUsPerDay = 86'400 * kUsPerS;
// Two epochs more than half a day apart in time of day are taken to straddle midnight.
constexpr std::int64_t kHalfDayUs = kUsPerDay / 2;

/// One receiver epoch while the log is read; dated and checked for order afterwards.
struct Epoch {
  std::int64_t tod_us = 0;
  std::optional<std::int64_t> day;
  std::size_t first_line = 0;
  std::size_t sentences = 0;
  bool gga_seen = false;
  int position_rank = 0;  // of the sentence the position came from: GGA 3, RMC 2, GLL 1
  double speed_quantum_mps = kInf;
  core::GpsFix fix;
};

// Sentences of one epoch may disagree (a chartplotter's RMC can carry an older position than
// its GGA, its GLL another solution). Rules, kept simple: the position comes from GGA when it
// has one (it also carries altitude and quality), else from RMC, else from GLL, so that a log
// keeps to one source from epoch to epoch; speed and course come together from whichever of RMC
// and VTG printed the speed with the finer resolution (the first one on a tie).
void merge(Epoch& e, const Sentence& s) {
  ++e.sentences;
  core::GpsFix& f = e.fix;
  const auto take_position = [&](int rank) {
    if (!s.position || rank <= e.position_rank) return;
    f.lat_deg = s.lat_deg;
    f.lon_deg = s.lon_deg;
    f.has_position = true;
    e.position_rank = rank;
  };
  if (s.kind == Kind::gga && !e.gga_seen) {
    e.gga_seen = true;
    f.quality = s.quality;
    f.satellites = s.satellites;
    f.hdop = s.hdop;
    if (s.position) f.alt_msl_m = s.alt_msl_m;
    take_position(3);
  }
  if (s.kind == Kind::rmc) {
    if (!e.day) e.day = s.day;
    take_position(2);
  }
  if (s.kind == Kind::gll) take_position(1);
  const bool keeps_course = !std::isnan(s.course_deg) || std::isnan(f.course_deg);
  if (s.velocity && s.speed_quantum_mps < e.speed_quantum_mps && keeps_course) {
    f.speed_mps = s.speed_mps;
    f.course_deg = s.course_deg;
    e.speed_quantum_mps = s.speed_quantum_mps;
  }
}

/// The day that puts `tod_us` closest in time to the reference epoch (midnight rollover).
std::int64_t nearestDay(std::int64_t ref_day, std::int64_t ref_tod_us, std::int64_t tod_us) {
  if (tod_us < ref_tod_us - kHalfDayUs) return ref_day + 1;
  if (tod_us > ref_tod_us + kHalfDayUs) return ref_day - 1;
  return ref_day;
}

std::string timeText(std::int64_t tod_us) {
  const std::int64_t ms = tod_us / 1000;
  return formatted("%02d:%02d:%02d.%03d", static_cast<int>(ms / 3'600'000),
                   static_cast<int>(ms / 60'000 % 60), static_cast<int>(ms / 1000 % 60),
                   static_cast<int>(ms % 1000));
}

/// yyyy-mm-dd of days since 1970-01-01.
std::string civilDate(std::int64_t days) {
  const core::CivilDate c = core::civilFromDays(days);
  return formatted("%04d-%02u-%02u", static_cast<int>(c.year), c.month, c.day);
}

/// Time of day alone when both epochs share a day, else with their dates.
std::pair<std::string, std::string> clocks(std::int64_t day_a, std::int64_t tod_a, std::int64_t day_b,
                                           std::int64_t tod_b) {
  if (day_a == day_b) return {timeText(tod_a), timeText(tod_b)};
  return {civilDate(day_a) + " " + timeText(tod_a), civilDate(day_b) + " " + timeText(tod_b)};
}



/// The sentences of a log grouped into epochs (one per fix time), counted in `st`, each bad line
/// noted through `note`.
template <typename Note>
std::vector<Epoch> readEpochs(std::string_view text, NmeaStats& st, Note note) {
  std::vector<Epoch> epochs;
  // VTG carries no time: it joins the epoch opened by the last timed GGA/RMC/GLL, if any.
  constexpr std::size_t kNoEpoch = static_cast<std::size_t>(-1);
  std::size_t current = kNoEpoch;
  // A ZDA before any open epoch: its day and time of day, for the next epoch.
  bool pending_date = false;
  bool gga_or_rmc_seen = false;  // with a time: a GLL-only receiver's GLL opens epochs, others' not
  std::int64_t pending_day = 0;
  std::int64_t pending_tod_us = 0;
  std::vector<std::string_view> fields;

  std::size_t line_no = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t nl = text.find('\n', pos);
    std::string_view line =
        text.substr(pos, nl == std::string_view::npos ? std::string_view::npos : nl - pos);
    pos = nl == std::string_view::npos ? text.size() : nl + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty()) continue;
    if (line[0] == '#') {
      ++st.comments;
      continue;
    }
    ++st.lines;

    const detail::DecodedLine decoded = detail::decodeLine(line, fields);
    if (decoded.verdict != Verdict::ok) {
      switch (decoded.verdict) {
        case Verdict::bad_checksum:
          ++st.bad_checksum;
          break;
        case Verdict::missing_checksum:
          ++st.missing_checksum;
          break;
        case Verdict::truncated:
          ++st.truncated;
          break;
        default:
          ++st.malformed;
          break;
      }
      note(line_no, decoded.what);
      continue;
    }
    if (!decoded.known) {
      ++st.other_sentences;
      continue;
    }
    const Sentence& s = decoded.sentence;
    ++st.used;

    // VTG carries no time, nor does an NMEA 1.x GLL: they join the open epoch.
    if (s.kind == Kind::vtg || (s.kind == Kind::gll && !s.tod_us)) {
      if (current != kNoEpoch) merge(epochs[current], s);
      continue;
    }
    if (s.kind == Kind::zda) {
      // A date without a fix: it dates the epoch it follows, or else the next one to open (a
      // GGA-only log with ZDA); the epochs around are dated from theirs.
      if (!s.tod_us || !s.day) continue;
      if (current == kNoEpoch) {
        pending_date = true;
        pending_day = *s.day;
        pending_tod_us = *s.tod_us;
      } else if (!epochs[current].day) {
        epochs[current].day = nearestDay(*s.day, *s.tod_us, epochs[current].tod_us);
      }
      continue;
    }
    // A timed sentence whose time differs from the open epoch's opens a new epoch.
    const bool opens_epoch = s.tod_us && (current == kNoEpoch || epochs[current].tod_us != *s.tod_us);
    if (s.kind == Kind::gll && gga_or_rmc_seen && opens_epoch) {
      // Beside GGA/RMC a GLL only adds to its own epoch: a GLL of another time is a stamp slip
      // (a chartplotter's GLL a second late) or an epoch whose GGA and RMC were lost, where it
      // would open an epoch that the next epoch's VTG joins.
      continue;
    }
    if (!s.tod_us) {
      // A receiver without a fix may omit the time; nothing after it belongs to the last epoch.
      current = kNoEpoch;
      continue;
    }
    if (s.kind != Kind::gll) gga_or_rmc_seen = true;
    if (opens_epoch) {
      Epoch e;
      e.tod_us = *s.tod_us;
      e.first_line = line_no;
      if (pending_date) e.day = nearestDay(pending_day, pending_tod_us, e.tod_us);
      pending_date = false;
      epochs.push_back(e);
      current = epochs.size() - 1;
    }
    merge(epochs[current], s);
  }

  return epochs;
}

/// Dates the epochs and appends, in time order, their fixes to `log`; an epoch whose time is not
/// after the last accepted one is counted and noted in `order_issues`, not used.
void dateEpochs(std::vector<Epoch>& epochs, const NmeaParams& params, NmeaLog& log,
                std::vector<NmeaIssue>& order_issues) {
  NmeaStats& st = log.stats;
  constexpr std::size_t kNoEpoch = static_cast<std::size_t>(-1);
  // Dates: the epoch's own RMC or ZDA date, else the nearest day to its neighbour (midnight
  // rollover). Epochs before the first date are dated backwards from it. A log without any
  // date takes the day of the frames' UTC that puts its first epoch nearest them, else stays on
  // 1970-01-01.
  std::vector<std::int64_t> days(epochs.size(), 0);
  const auto first_dated =
      std::find_if(epochs.begin(), epochs.end(), [](const Epoch& e) { return e.day.has_value(); });
  auto k = static_cast<std::size_t>(std::distance(epochs.begin(), first_dated));
  log.dated_by = k < epochs.size() ? DateSource::sentences : DateSource::none;
  if (k == epochs.size() && !epochs.empty() && std::isfinite(params.frames_utc_s)) {
    const auto frames_us = static_cast<std::int64_t>(std::llround(params.frames_utc_s * 1e6));
    const std::int64_t frames_day = frames_us >= 0 ? frames_us / kUsPerDay : (frames_us + 1) / kUsPerDay - 1;
    epochs[0].day = nearestDay(frames_day, frames_us - frames_day * kUsPerDay, epochs[0].tod_us);
    log.dated_by = DateSource::frames;
    k = 0;
  }
  if (k < epochs.size()) {
    days[k] = *epochs[k].day;
    for (std::size_t i = k; i-- > 0;)
      days[i] = nearestDay(days[i + 1], epochs[i + 1].tod_us, epochs[i].tod_us);
  }

  std::size_t last = kNoEpoch;  // last accepted epoch
  PlausibilityScreen plausible(params.plausibility);
  for (std::size_t i = 0; i < epochs.size(); ++i) {
    Epoch& e = epochs[i];
    if (e.day) {
      days[i] = *e.day;
    } else if (i >= k && i > 0) {
      const std::size_t ref = last != kNoEpoch ? last : i - 1;
      days[i] = nearestDay(days[ref], epochs[ref].tod_us, e.tod_us);
    }
    const std::int64_t utc_us = days[i] * kUsPerDay + e.tod_us;
    if (last != kNoEpoch) {
      const std::int64_t last_utc_us = days[last] * kUsPerDay + epochs[last].tod_us;
      if (utc_us <= last_utc_us) {
        ++st.time_backwards;
        st.used -= e.sentences;  // decoded, but not used
        if (order_issues.size() < params.max_issues) {
          const char* how = utc_us == last_utc_us ? "time repeated" : "time went backwards";
          const auto [now, before] = clocks(days[i], e.tod_us, days[last], epochs[last].tod_us);
          order_issues.push_back(
              {e.first_line, formatted("%s (%s after %s)", how, now.c_str(), before.c_str())});
        }
        continue;
      }
    }
    // Integer microseconds first, one division last: the double is the nearest to the exact time.
    e.fix.utc_s = static_cast<double>(utc_us) / static_cast<double>(kUsPerS);
    if (const auto bad = plausible.screen(e.fix)) {
      ++st.implausible;
      st.used -= e.sentences;
      ImplausibleEpochs& kind = log.implausible[static_cast<std::size_t>(bad->kind)];
      if (kind.count++ == 0) kind.first = {e.first_line, bad->what};
      continue;
    }
    last = i;
    log.fixes.push_back(e.fix);
    log.fix_lines.push_back(e.first_line);
  }
}

}  // namespace

NmeaLog parseNmea(std::string_view text, const NmeaParams& params) {
  NmeaLog log;
  NmeaStats& st = log.stats;
  std::vector<NmeaIssue> line_issues;
  const auto note = [&](std::size_t line, std::string what) {
    if (line_issues.size() < params.max_issues) line_issues.push_back({line, std::move(what)});
  };

  std::vector<Epoch> epochs = readEpochs(text, st, note);
  std::vector<NmeaIssue> order_issues;
  dateEpochs(epochs, params, log, order_issues);

  std::merge(line_issues.begin(), line_issues.end(), order_issues.begin(), order_issues.end(),
             std::back_inserter(log.issues),
             [](const NmeaIssue& a, const NmeaIssue& b) { return a.line < b.line; });
  if (log.issues.size() > params.max_issues) log.issues.resize(params.max_issues);
  return log;
}

}  // namespace monoalt::gps

