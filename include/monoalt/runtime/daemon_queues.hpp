// The daemon's hand-overs between threads: a bounded queue that drops the oldest item (capture ->
// pipeline: a late frame is worth less than the next one) and a latest-value slot (fixes, results).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <stop_token>

namespace monoalt::runtime {

template <typename T>
class DropOldestQueue {
public:
  explicit DropOldestQueue(std::size_t capacity) : capacity_(capacity < 1 ? 1 : capacity) {}

  /// Never blocks: when full, the oldest item is dropped and counted.
  void push(T item) {
    {
      std::lock_guard lock(mutex_);
      if (queue_.size() >= capacity_) {
        queue_.pop_front();
        ++dropped_;
      }
      queue_.push_back(std::move(item));
    }
    changed_.notify_one();
  }

  /// The producer is done for good (end of a recording): pop() returns nullopt once it is empty.
  void close() {
    {
      std::lock_guard lock(mutex_);
      closed_ = true;
    }
    changed_.notify_all();
  }

  /// Waits for an item; nullopt once stop is requested, or closed and empty.
  std::optional<T> pop(const std::stop_token& stop) {
    std::unique_lock lock(mutex_);
    if (!changed_.wait(lock, stop, [&] { return !queue_.empty() || closed_; }) || queue_.empty()) {
      return std::nullopt;
    }
    T item = std::move(queue_.front());
    queue_.pop_front();
    return item;
  }

  [[nodiscard]] std::uint64_t dropped() const {
    std::lock_guard lock(mutex_);
    return dropped_;
  }
  [[nodiscard]] std::size_t size() const {
    std::lock_guard lock(mutex_);
    return queue_.size();
  }

private:
  std::size_t capacity_;
  mutable std::mutex mutex_;
  std::condition_variable_any changed_;
  std::deque<T> queue_;
  std::uint64_t dropped_ = 0;
  bool closed_ = false;
};

/// The newest value and a version that counts the stores, so a reader can tell it is new.
template <typename T>
class LatestSlot {
public:
  void store(T value) {
    std::lock_guard lock(mutex_);
    value_ = std::move(value);
    ++version_;
  }
  /// (value, version); version 0 means nothing stored yet.
  [[nodiscard]] std::pair<T, std::uint64_t> load() const {
    std::lock_guard lock(mutex_);
    return {value_, version_};
  }
  [[nodiscard]] std::uint64_t version() const {
    std::lock_guard lock(mutex_);
    return version_;
  }

private:
  mutable std::mutex mutex_;
  T value_{};
  std::uint64_t version_ = 0;
};

}  // namespace monoalt::runtime
