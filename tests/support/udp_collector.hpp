// A UDP peer on loopback for the daemon's MAVLink link: collects every frame sent to its port on
// its own thread, and sends back to where the first came from (as a router or autopilot does).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <span>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "monoalt/mavlink/messages.hpp"

namespace monoalt::test {

struct Received {
  mavlink::Frame frame;
  std::chrono::steady_clock::time_point at;
};

/// Collects every MAVLink frame sent to a loopback UDP port, on its own thread, until stopped.
class UdpCollector {
 public:
  UdpCollector() {
    fd_ = socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    socklen_t n = sizeof a;
    getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n);
    port_ = ntohs(a.sin_port);
    thread_ = std::thread([this] { run(); });
  }
  ~UdpCollector() {
    stop();
    close(fd_);
  }
  UdpCollector(const UdpCollector&) = delete;
  UdpCollector& operator=(const UdpCollector&) = delete;

  [[nodiscard]] int port() const { return port_; }
  void stop() {
    done_ = true;
    if (thread_.joinable()) thread_.join();
  }
  /// After stop().
  [[nodiscard]] const std::vector<Received>& frames() const { return frames_; }
  [[nodiscard]] std::size_t badFrames() const { return bad_; }
  /// A datagram has come: reply() knows where to.
  [[nodiscard]] bool hasSource() const { return have_source_; }
  /// Sends `bytes` back to where the first datagram came from (the daemon's link socket).
  bool reply(const std::vector<std::uint8_t>& bytes) {
    if (!have_source_) return false;
    return sendto(fd_, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&source_), sizeof source_) ==
           static_cast<ssize_t>(bytes.size());
  }

 private:
  void run() {
    while (!done_) {
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 50) <= 0) continue;
      std::uint8_t buf[2048];
      sockaddr_in from{};
      socklen_t from_length = sizeof from;
      const ssize_t n = recvfrom(fd_, buf, sizeof buf, 0, reinterpret_cast<sockaddr*>(&from), &from_length);
      if (n <= 0) continue;
      if (!have_source_) {
        source_ = from;
        have_source_ = true;
      }
      const auto at = std::chrono::steady_clock::now();
      const mavlink::Decoded d = mavlink::decodeAll(std::span(buf, static_cast<std::size_t>(n)));
      bad_ += d.bad_frames;
      for (const auto& f : d.frames) frames_.push_back({f, at});
    }
  }

  int fd_ = -1;
  int port_ = 0;
  std::atomic<bool> done_{false};
  std::thread thread_;
  std::vector<Received> frames_;
  std::size_t bad_ = 0;
  std::atomic<bool> have_source_{false};
  sockaddr_in source_{};
};

}  // namespace monoalt::test
