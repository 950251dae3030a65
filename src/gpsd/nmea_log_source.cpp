// NMEA log playback: the log parsed once, its raw sentences grouped by epoch, both handed out as
// the clock reaches each epoch's time.
#include "monoalt/gpsd/nmea_log_source.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <utility>

namespace monoalt::gpsd {
namespace {

struct NumberedLine {
  std::size_t line = 0;  // 1-based, counted as parseNmea counts them
  std::string text;
};

// The sentences a receiver would have sent through gpsd: well-formed ones (gpsd drops a sentence
// whose checksum fails; comment lines are the log's, not the receiver's), line endings removed.
std::vector<NumberedLine> sentenceLines(std::string_view text) {
  std::vector<NumberedLine> out;
  std::size_t line_no = 0;
  for (std::size_t pos = 0; pos < text.size();) {
    const std::size_t nl = text.find('\n', pos);
    std::string_view line = text.substr(pos, nl == std::string_view::npos ? std::string_view::npos : nl - pos);
    pos = nl == std::string_view::npos ? text.size() : nl + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty() || line.front() == '#' || !gps::checkSentence(line).empty()) continue;
    out.push_back({line_no, std::string(line)});
  }
  return out;
}

std::string noFixError(const std::string& name, const gps::NmeaLog& log) {
  std::string what = name + ": no usable GPS fix in " + std::to_string(log.stats.lines) + " lines";
  if (!log.issues.empty()) {
    what += " (line " + std::to_string(log.issues.front().line) + ": " + log.issues.front().what + ")";
  }
  return what;
}

}  // namespace

NmeaLogSource::NmeaLogSource(std::string_view text, std::string name, LogClock clock, const gps::NmeaParams& params)
    : name_(std::move(name)), clock_(std::move(clock)) {
  if (!clock_.now_utc_s || !clock_.wait_s) throw GpsSourceError(name_ + ": an NMEA log needs a clock to play on");
  // A log without any date is dated from the clock it plays on (with --from-bundle, the frames').
  gps::NmeaParams read = params;
  if (!std::isfinite(read.frames_utc_s)) read.frames_utc_s = clock_.now_utc_s();
  gps::NmeaLog log = gps::parseNmea(text, read);
  if (log.fixes.empty()) throw GpsSourceError(noFixError(name_, log));
  stats_ = log.stats;
  fixes_ = std::move(log.fixes);
  sentences_.resize(fixes_.size());
  // A line goes with the last epoch begun at or before it (lines before the first, with the
  // first): a receiver sends an epoch's sentences after its first one.
  std::size_t k = 0;
  for (NumberedLine& l : sentenceLines(text)) {
    while (k + 1 < fixes_.size() && log.fix_lines[k + 1] <= l.line) ++k;
    sentences_[k].push_back(std::move(l.text));
  }
}

std::unique_ptr<NmeaLogSource> NmeaLogSource::open(const std::string& path, LogClock clock,
                                                   const gps::NmeaParams& params) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw GpsSourceError(path + ": cannot read NMEA log");
  std::ostringstream text;
  text << in.rdbuf();
  return std::make_unique<NmeaLogSource>(text.str(), path, std::move(clock), params);
}

GpsPoll NmeaLogSource::poll(double timeout_s) {
  GpsPoll p;
  p.connected = true;
  double now = clock_.now_utc_s();
  if (next_ == fixes_.size() || fixes_[next_].utc_s > now) {
    const double until_next = next_ < fixes_.size() ? fixes_[next_].utc_s - now : timeout_s;
    clock_.wait_s(std::min(timeout_s, until_next));
    now = clock_.now_utc_s();
  }
  for (; next_ < fixes_.size() && fixes_[next_].utc_s <= now; ++next_) {
    p.fixes.push_back(fixes_[next_]);
    for (std::string& s : sentences_[next_]) p.nmea.push_back(std::move(s));
  }
  return p;
}

}  // namespace monoalt::gpsd
