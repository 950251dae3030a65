// Fuzz target: the frames CSV of a file source (capture::parseFramesCsv, what readFramesCsv does
// with the file's text). The documented error is CaptureError; anything else escaping fails.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "monoalt/capture/frame_source.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const auto utc = monoalt::capture::parseFramesCsv(text, "fuzz.csv");
    if (utc.empty()) std::abort();  // "no frames" is an error, never an empty result
    for (std::size_t i = 0; i < utc.size(); ++i) {
      if (!std::isfinite(utc[i]) || (i > 0 && !(utc[i] > utc[i - 1]))) std::abort();
    }
  } catch (const monoalt::capture::CaptureError&) {
  }
  return 0;
}
