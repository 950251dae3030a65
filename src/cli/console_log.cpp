// The stderr message format of console_log.hpp, as an spdlog pattern flag for the level word.
#include "cli/console_log.hpp"

#include <memory>
#include <vector>

#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/rotating_file_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

namespace monoalt::cli {
namespace {

/// %* : "error: ", "warning: ", nothing for info; spdlog's own names would say "critical" and "info".
class LevelWord final : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm&, spdlog::memory_buf_t& dest) override {
    const std::string_view word = [&]() -> std::string_view {
      switch (msg.level) {
        case spdlog::level::critical:
        case spdlog::level::err:
          return "error: ";
        case spdlog::level::warn:
          return "warning: ";
        case spdlog::level::debug:
          return "debug: ";
        case spdlog::level::trace:
          return "trace: ";
        default:
          return "";
      }
    }();
    dest.append(word.data(), word.data() + word.size());
  }
  [[nodiscard]] std::unique_ptr<custom_flag_formatter> clone() const override { return std::make_unique<LevelWord>(); }
};

void install(std::vector<spdlog::sink_ptr> sinks, const char* pattern) {
  auto logger = std::make_shared<spdlog::logger>("monoalt", sinks.begin(), sinks.end());
  auto formatter = std::make_unique<spdlog::pattern_formatter>();
  formatter->add_flag<LevelWord>('*').set_pattern(pattern);
  logger->set_formatter(std::move(formatter));
  logger->flush_on(spdlog::level::info);
  spdlog::set_default_logger(logger);
}

}  // namespace

void useConsoleLog() { install({std::make_shared<spdlog::sinks::stderr_color_sink_mt>()}, "monoalt: %^%*%$%v"); }

void useDaemonLog(const std::string& file) {
  // A rotating file of 10 MB x 5: a day's flying fits, a full disk does not happen.
  std::vector<spdlog::sink_ptr> sinks{std::make_shared<spdlog::sinks::stderr_color_sink_mt>()};
  if (!file.empty()) sinks.push_back(std::make_shared<spdlog::sinks::rotating_file_sink_mt>(file, 10 * 1024 * 1024, 5));
  install(std::move(sinks), "[%Y-%m-%d %H:%M:%S.%e] monoalt: %^%*%$%v");
}

std::string oneLine(const std::string& text) {
  std::string out;
  for (const char c : text) {
    if (c == '\n') {
      while (!out.empty() && out.back() == ' ') out.pop_back();
      if (!out.empty()) out += "; ";
    } else if (c != '\r') {
      out += c;
    }
  }
  while (!out.empty() && (out.back() == ' ' || out.back() == ';')) out.pop_back();
  return out;
}

}  // namespace monoalt::cli
