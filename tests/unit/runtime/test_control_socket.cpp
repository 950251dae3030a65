// The control socket: the request parser (a table), and the server with many clients at once,
// stalled ones beside a MANUAL that must still be answered at once, bounded lines and idle time,
// the socket file's mode, stale and live sockets.
#include <gtest/gtest.h>

#include <grp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <optional>
#include <thread>
#include <vector>

#include "monoalt/runtime/control_socket.hpp"

namespace monoalt::runtime {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

struct ParseRow {
  std::string line;
  std::optional<ControlCommand> command;
  std::string error_part;  ///< in the error when not a request
};

TEST(ControlRequestParse, Table) {
  const std::vector<ParseRow> rows = {
      {"auto", ControlCommand::automatic, ""},
      {"manual", ControlCommand::manual, ""},
      {"status", ControlCommand::status, ""},
      {"  manual \r", ControlCommand::manual, ""},
      {"\tauto\t", ControlCommand::automatic, ""},
      {"", std::nullopt, "empty request"},
      {" \r", std::nullopt, "empty request"},
      {"AUTO", std::nullopt, "unknown request 'AUTO'"},
      {"auto manual", std::nullopt, "unknown request 'auto manual'"},
      {"manua", std::nullopt, "unknown request 'manua'"},
      {std::string("man\0ual", 7), std::nullopt, "unknown request 'man?ual'"},
      {"\x01\xff", std::nullopt, "unknown request '?" "?'"},
      {std::string(100, 'x'), std::nullopt, "unknown request '" + std::string(40, 'x') + "...'"},
  };
  for (const ParseRow& r : rows) {
    const ControlRequest got = parseControlRequest(r.line);
    EXPECT_EQ(got.command, r.command) << "'" << r.line << "'";
    if (r.command) {
      EXPECT_TRUE(got.error.empty()) << got.error;
    } else {
      EXPECT_NE(got.error.find(r.error_part), std::string::npos) << got.error;
      for (const char ch : got.error) EXPECT_TRUE(ch >= 0x20 && ch < 0x7f) << "unprintable in " << got.error;
    }
  }
}

TEST(ControlRequestParse, LineEndsAtTheFirstNewline) {
  EXPECT_EQ(requestLineLength("manual\n"), 6U);
  EXPECT_EQ(requestLineLength("auto\nstatus\n"), 4U);
  EXPECT_EQ(requestLineLength("\n"), 0U);
  EXPECT_FALSE(requestLineLength("manual"));
  EXPECT_FALSE(requestLineLength(""));
}

/// A short directory for socket paths (sun_path holds 108 bytes), removed at the end.
class ControlSocket : public ::testing::Test {
protected:
  void SetUp() override {
    char tmpl[] = "/tmp/monoalt-ctl-test-XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    path_ = dir_ + "/ctl.sock";
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  /// A server that answers like the daemon's handler and counts the requests it got.
  std::unique_ptr<ControlSocketServer> serve(ControlSocketLimits limits = {}) {
    return std::make_unique<ControlSocketServer>(
        path_,
        [this](ControlCommand c) {
          ++handled_;
          return std::string("OK ") + controlWord(c) + "\n";
        },
        limits);
  }
  /// A connected client that sends `text` (maybe nothing) and then stalls.
  [[nodiscard]] int connectClient(const std::string& text = "") const {
    const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", path_.c_str());
    EXPECT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0) << std::strerror(errno);
    if (!text.empty()) {
      EXPECT_EQ(send(fd, text.data(), text.size(), MSG_NOSIGNAL), static_cast<ssize_t>(text.size()));
    }
    return fd;
  }
  /// What the server sends until it closes, or until `timeout`; `closed` says which.
  static std::string readUntilClosed(int fd, std::chrono::milliseconds timeout, bool& closed) {
    std::string out;
    closed = false;
    const auto deadline = Clock::now() + timeout;
    char buf[256];
    while (Clock::now() < deadline) {
      pollfd p{fd, POLLIN, 0};
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      if (poll(&p, 1, static_cast<int>(std::max<long long>(left, 0))) <= 0) break;
      const ssize_t n = read(fd, buf, sizeof buf);
      if (n <= 0) {
        closed = true;
        break;
      }
      out.append(buf, static_cast<std::size_t>(n));
    }
    return out;
  }

  std::string dir_, path_;
  std::atomic<int> handled_{0};
};

// SPEC section 11: a stalled client never delays MANUAL. Ten clients connect and send nothing
// (or half a request); each MANUAL beside them is answered within 100 ms.
TEST_F(ControlSocket, ManualIsAnsweredWithin100msBesideTenStalledClients) {
  auto server = serve();
  std::vector<int> stalled;
  for (int i = 0; i < 10; ++i) stalled.push_back(connectClient(i % 2 == 0 ? "" : "man"));
  std::this_thread::sleep_for(50ms);  // all of them accepted and waiting
  double worst_ms = 0.0;
  for (int i = 0; i < 5; ++i) {
    const auto t0 = Clock::now();
    const std::string reply = controlRequest(path_, "manual", 1.0);
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    EXPECT_EQ(reply, "OK manual\n");
    worst_ms = std::max(worst_ms, ms);
  }
  EXPECT_LT(worst_ms, 100.0);
  std::printf("[ ctl      ] manual beside 10 stalled clients: slowest of 5 answered in %.2f ms\n", worst_ms);
  // The stalled ones are still connected (their idle time, 5 s, has not passed) and still served.
  bool closed = false;
  const int half = stalled[1];
  ASSERT_EQ(send(half, "ual\n", 4, MSG_NOSIGNAL), 4);
  EXPECT_EQ(readUntilClosed(half, 1000ms, closed), "OK manual\n");
  EXPECT_TRUE(closed);
  for (const int fd : stalled) close(fd);
}

TEST_F(ControlSocket, ManyClientsAtOnceAreEachAnswered) {
  auto server = serve();
  std::vector<std::jthread> threads;
  std::atomic<int> ok{0};
  for (int i = 0; i < 20; ++i) {
    threads.emplace_back([&, i] {
      const bool status = i % 2 == 0;
      if (controlRequest(path_, status ? "status" : "auto", 2.0) == (status ? "OK status\n" : "OK auto\n")) ++ok;
    });
  }
  threads.clear();
  EXPECT_EQ(ok.load(), 20);
}

TEST_F(ControlSocket, ALineLongerThanTheBoundIsAnErrorAndClosed) {
  auto server = serve();
  bool closed = false;
  const int fd = connectClient(std::string(300, 'a'));  // no newline, past 256 bytes
  const std::string reply = readUntilClosed(fd, 1000ms, closed);
  EXPECT_EQ(reply, "ERROR: request longer than 256 bytes\n");
  EXPECT_TRUE(closed);
  close(fd);
  // 256 bytes and a newline is a line (and not a request).
  const int at_bound = connectClient(std::string(256, ' ') + "\n");
  EXPECT_EQ(readUntilClosed(at_bound, 1000ms, closed), "ERROR: empty request (auto, manual, status)\n");
  close(at_bound);
  EXPECT_EQ(handled_.load(), 0);
}

TEST_F(ControlSocket, AnIdleClientIsClosedAfterTheIdleTimeout) {
  ControlSocketLimits limits;
  limits.idle_timeout_s = 0.2;
  auto server = serve(limits);
  const auto t0 = Clock::now();
  const int fd = connectClient("auto");  // half a request, then nothing
  bool closed = false;
  EXPECT_EQ(readUntilClosed(fd, 2000ms, closed), "");
  const double s = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_TRUE(closed);
  EXPECT_GE(s, 0.19);
  EXPECT_LT(s, 1.0);
  close(fd);
  EXPECT_EQ(handled_.load(), 0);  // half a request is never acted on
}

// Past the limit, clients that connect and say nothing never keep a request out: the one idle
// the longest is closed to make room (a trial held 70 stalled clients and `ctl manual` was
// refused "busy" until their idle timeout).
TEST_F(ControlSocket, PastTheClientLimitTheLongestIdleMakesRoomAndManualIsServed) {
  ControlSocketLimits limits;
  limits.max_clients = 2;
  auto server = serve(limits);
  const int a = connectClient();
  std::this_thread::sleep_for(50ms);  // a is the longest idle, whatever the server thread's pace
  const int b = connectClient();
  std::this_thread::sleep_for(50ms);
  bool closed = false;
  const int c = connectClient("manual\n");
  EXPECT_EQ(readUntilClosed(c, 3000ms, closed), "OK manual\n");
  close(c);
  bool a_closed = false;
  EXPECT_EQ(readUntilClosed(a, 1000ms, a_closed), "");
  EXPECT_TRUE(a_closed) << "the longest idle client was not closed";
  // b keeps its slot and is served when it speaks.
  ASSERT_EQ(send(b, "status\n", 7, MSG_NOSIGNAL), 7);
  bool b_closed = false;
  EXPECT_EQ(readUntilClosed(b, 1000ms, b_closed), "OK status\n");
  close(a);
  close(b);
}

TEST_F(ControlSocket, RequestWithoutNewlineEndsAtTheClientsShutdown) {
  auto server = serve();
  const int fd = connectClient("status");
  shutdown(fd, SHUT_WR);
  bool closed = false;
  EXPECT_EQ(readUntilClosed(fd, 1000ms, closed), "OK status\n");
  close(fd);
}

TEST_F(ControlSocket, SocketFileIsMode0660AndGroupMonoaltWhereItExists) {
  auto server = serve();
  struct stat st {};
  ASSERT_EQ(stat(path_.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  EXPECT_EQ(st.st_mode & 0777, 0660U);
  if (const group* g = getgrnam("monoalt"); g != nullptr && getuid() == 0) {
    EXPECT_EQ(st.st_gid, g->gr_gid);
  }
  server.reset();
  EXPECT_FALSE(std::filesystem::exists(path_)) << "socket file left behind";
}

TEST_F(ControlSocket, AStaleSocketIsReplacedALiveOneRefused) {
  {
    // A socket file nobody listens on: what a daemon killed by SIGKILL leaves.
    const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", path_.c_str());
    ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
    close(fd);
  }
  ASSERT_TRUE(std::filesystem::exists(path_));
  auto server = serve();
  EXPECT_EQ(controlRequest(path_, "status", 1.0), "OK status\n");
  try {
    ControlSocketServer second(path_, [](ControlCommand) { return std::string("second\n"); });
    FAIL() << "a second server took a live daemon's socket";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("another monoalt daemon"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path_), std::string::npos) << e.what();
  }
  EXPECT_EQ(controlRequest(path_, "status", 1.0), "OK status\n");  // the first still serves
}

}  // namespace
}  // namespace monoalt::runtime
