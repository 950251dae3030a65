// FFmpeg's log level, set once per process for the reader and the writers alike, and its messages
// in monoalt's one format (through spdlog), never FFmpeg's own "[matroska,webm @ 0x...] ..." lines.
#pragma once

#include <cstdarg>
#include <mutex>
#include <string>

#include <spdlog/spdlog.h>

extern "C" {
#include <libavutil/log.h>
}

namespace monoalt::capture {

/// One FFmpeg message as a monoalt warning naming the FFmpeg component: "FFmpeg matroska,webm:
/// File ended prematurely" (a recording cut short by a kill or a full disk). Errors only reach
/// here; monoalt reports what fails itself, so they are warnings. A message FFmpeg sends in parts
/// is put together per thread.
inline void ffmpegLogToSpdlog(void* component, int level, const char* format, va_list args) {
  if (level > av_log_get_level()) return;
  thread_local std::string pending;
  char text[1024];
  int print_prefix = 0;
  av_log_format_line2(component, level, format, args, text, sizeof text, &print_prefix);
  pending += text;
  if (pending.empty() || pending.back() != '\n') return;
  while (!pending.empty() && (pending.back() == '\n' || pending.back() == '\r')) pending.pop_back();
  const AVClass* cls = component != nullptr ? *static_cast<AVClass**>(component) : nullptr;
  const char* name = cls != nullptr && cls->item_name != nullptr ? cls->item_name(component) : "";
  spdlog::warn("FFmpeg{}{}: {}", *name != '\0' ? " " : "", name, pending);
  pending.clear();
}

/// FFmpeg logs errors only, as OpenCV's FFmpeg backend has it: monoalt reports what fails itself.
inline void quietFfmpeg() {
  static std::once_flag once;
  std::call_once(once, [] {
    av_log_set_level(AV_LOG_ERROR);
    av_log_set_callback(ffmpegLogToSpdlog);
  });
}

}  // namespace monoalt::capture
