// FFmpeg's log level, set once per process for the reader and the writers alike.
#pragma once

#include <mutex>

extern "C" {
#include <libavutil/log.h>
}

namespace monoalt::capture {

/// FFmpeg logs errors only, as OpenCV's FFmpeg backend has it: monoalt reports what fails itself.
inline void quietFfmpeg() {
  static std::once_flag once;
  std::call_once(once, [] { av_log_set_level(AV_LOG_ERROR); });
}

}  // namespace monoalt::capture
