// Decode-ahead frame source.
#include "monoalt/capture/prefetch_source.hpp"

namespace monoalt::capture {

PrefetchSource::PrefetchSource(std::unique_ptr<FrameSource> inner, std::size_t depth)
    : inner_(std::move(inner)), description_(inner_->describe()), depth_(depth < 1 ? 1 : depth) {
  worker_ = std::jthread([this](std::stop_token stop) { run(stop); });
}

PrefetchSource::~PrefetchSource() {
  worker_.request_stop();
  changed_.notify_all();
}

void PrefetchSource::run(std::stop_token stop) {
  for (;;) {
    core::Frame frame;
    bool got = false;
    std::exception_ptr fault;
    try {
      got = inner_->next(frame);
    } catch (...) {
      fault = std::current_exception();
    }
    std::unique_lock lock(mutex_);
    if (!got) {
      finished_ = true;
      fault_ = fault;
      changed_.notify_all();
      return;
    }
    if (!changed_.wait(lock, stop, [&] { return queue_.size() < depth_; })) return;  // stop requested
    queue_.push_back(std::move(frame));
    changed_.notify_all();
  }
}

bool PrefetchSource::next(core::Frame& frame) {
  std::unique_lock lock(mutex_);
  changed_.wait(lock, [&] { return !queue_.empty() || finished_; });
  if (!queue_.empty()) {
    frame = std::move(queue_.front());
    queue_.pop_front();
    changed_.notify_all();
    return true;
  }
  if (fault_) std::rethrow_exception(fault_);
  return false;
}

}  // namespace monoalt::capture
