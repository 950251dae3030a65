// PrefetchSource: decodes ahead on its own thread so replay's pipeline never waits on the
// codec; a bounded, blocking, lossless queue (replay must see every frame, in order).
#pragma once

#include <condition_variable>
#include <deque>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>

#include "monoalt/capture/frame_source.hpp"

namespace monoalt::capture {

class PrefetchSource final : public FrameSource {
public:
  /// Takes ownership of `inner`; at most `depth` decoded frames wait in memory.
  PrefetchSource(std::unique_ptr<FrameSource> inner, std::size_t depth = 4);
  ~PrefetchSource() override;  ///< stops and joins the decoder thread

  /// Same sequence as the inner source, faults included (rethrown at the frame where they happened).
  bool next(core::Frame& frame) override;
  [[nodiscard]] std::string describe() const override { return description_; }

private:
  void run(std::stop_token stop);

  std::unique_ptr<FrameSource> inner_;
  std::string description_;
  std::size_t depth_;
  std::mutex mutex_;
  std::condition_variable_any changed_;
  std::deque<core::Frame> queue_;
  bool finished_ = false;
  std::exception_ptr fault_;
  std::jthread worker_;
};

}  // namespace monoalt::capture
