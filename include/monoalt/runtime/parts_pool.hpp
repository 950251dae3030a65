// A pool of worker threads that, with the caller, runs the parts of one step (the downward
// matcher's blocks): the vision::PartsExecutor the pure pipeline is given by its driver.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "monoalt/vision/motion_field.hpp"

namespace monoalt::runtime {

/// threads - 1 worker threads; run() also works on the caller's thread and returns when every
/// part is done, rethrowing the first exception a part threw.
class PartsPool {
public:
  explicit PartsPool(int threads) {
    for (int k = 1; k < threads; ++k) threads_.emplace_back([this] { loop(); });
  }
  ~PartsPool() {
    {
      const std::lock_guard lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    for (std::thread& t : threads_) t.join();
  }
  PartsPool(const PartsPool&) = delete;
  PartsPool& operator=(const PartsPool&) = delete;

  void run(int parts, const std::function<void(int)>& work) {
    {
      const std::lock_guard lock(mutex_);
      work_ = &work;
      parts_ = parts;
      next_ = 0;
      finished_ = 0;
      error_ = nullptr;
      ++generation_;
    }
    wake_.notify_all();
    take();
    std::unique_lock lock(mutex_);
    done_.wait(lock, [&] { return finished_ == parts_; });
    work_ = nullptr;
    if (error_) std::rethrow_exception(error_);
  }

private:
  void loop() {
    std::uint64_t seen = 0;
    for (;;) {
      {
        std::unique_lock lock(mutex_);
        wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
        if (stop_) return;
        seen = generation_;
      }
      take();
    }
  }
  /// Runs parts until none is left.
  void take() {
    for (;;) {
      const std::function<void(int)>* work = nullptr;
      int part = 0;
      {
        const std::lock_guard lock(mutex_);
        if (work_ == nullptr || next_ >= parts_) return;
        work = work_;
        part = next_++;
      }
      std::exception_ptr error;
      try {
        (*work)(part);
      } catch (...) {
        error = std::current_exception();
      }
      const std::lock_guard lock(mutex_);
      if (error && !error_) error_ = error;
      if (++finished_ == parts_) done_.notify_all();
    }
  }

  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(int)>* work_ = nullptr;
  int parts_ = 0, next_ = 0, finished_ = 0;
  std::uint64_t generation_ = 0;
  bool stop_ = false;
  std::exception_ptr error_;
  std::vector<std::thread> threads_;
};


/// The executor for `threads` parts: empty (everything on the caller's thread) for one thread.
/// The pool lives as long as the returned function (and its copies).
inline vision::PartsExecutor makePartsExecutor(int threads) {
  if (threads <= 1) return {};
  auto pool = std::make_shared<PartsPool>(threads);
  return [pool](int parts, const std::function<void(int)>& work) { pool->run(parts, work); };
}

}  // namespace monoalt::runtime
