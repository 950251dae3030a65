// The daemon without devices or a display, its control socket's modes, and its start-up usage errors.
#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <thread>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include "daemon_test_support.hpp"
#include "support/test_data.hpp"

namespace monoalt::test {
namespace {

using namespace std::chrono_literals;

TEST(Daemon, WithoutDevicesItRunsRaisesAlarmsNamingThemAndRefusesAuto) {
  const std::string dir = scratchDir("daemon_no_devices");
  const std::string socket = dir + "/ctl.sock", log = dir + "/run.log";
  ChildProcess daemon(
      {monoaltBinary(), "run", "--headless", "--socket", socket, "--set", "capture.down.device=/dev/video99", "--set",
       "capture.forward.device=/dev/video98", "--set", "dac.device=/dev/comedi99", "--set", "gps.host=127.0.0.1",
       "--set", "gps.port=" + std::to_string(freeLoopbackPort())},
      log);
  const std::string status = waitStatus(socket, 10.0, [](const std::string& s) {
    return s.find("/dev/video99") != std::string::npos && s.find("/dev/video98") != std::string::npos;
  });
  EXPECT_NE(status.find("down: DOWN"), std::string::npos) << status;
  EXPECT_NE(status.find("dac: FAILED /dev/comedi99: no such comedi device"), std::string::npos) << status;
  EXPECT_NE(status.find("down camera: /dev/video99: no such capture device"), std::string::npos) << status;
  const CommandResult go = ctl(socket, "auto");
  EXPECT_EQ(go.exit_code, 1);
  EXPECT_EQ(go.output.rfind("REFUSED: no D/A outputs (/dev/comedi99: ", 0), 0U) << go.output;
  EXPECT_EQ(ctl(socket, "manual").output, "OK MANUAL\n");
  // The daemon's socket: mode 0660, and ten clients that connect and say nothing delay no one
  // (test_control_socket times it to the millisecond; here the whole ctl process, start to exit).
  struct stat st {};
  ASSERT_EQ(stat(socket.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0660U);
  std::vector<int> idle;
  for (int i = 0; i < 10; ++i) {
    idle.push_back(::socket(AF_UNIX, SOCK_STREAM, 0));
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::snprintf(a.sun_path, sizeof a.sun_path, "%s", socket.c_str());
    EXPECT_EQ(connect(idle.back(), reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  }
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(ctl(socket, "manual").output, "OK MANUAL\n");
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
  for (const int fd : idle) close(fd);
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(10.0), 0) << readFile(log);
  const std::string text = readFile(log);
  EXPECT_NE(text.find("ALARM dac: /dev/comedi99: no such comedi device"), std::string::npos) << text;
  EXPECT_NE(text.find("AUTO refused (monoalt ctl): no D/A outputs"), std::string::npos) << text;
}

/// An "X server" on 127.0.0.1:6000+N that takes each connection and hangs up at once, as a server
/// that refuses the client does: DISPLAY=127.0.0.1:N then connects but no window can open.
class HangUpXServer {
 public:
  HangUpXServer() {
    for (int n = 50; n < 400 && display_ < 0; ++n) {
      fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
      sockaddr_in a{};
      a.sin_family = AF_INET;
      a.sin_port = htons(static_cast<std::uint16_t>(6000 + n));
      a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
      if (bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 && listen(fd_, 8) == 0) {
        display_ = n;
      } else {
        close(fd_);
      }
    }
    if (display_ < 0) return;
    thread_ = std::jthread([this](std::stop_token stop) {
      while (!stop.stop_requested()) {
        pollfd p{fd_, POLLIN, 0};
        if (poll(&p, 1, 50) > 0) close(accept(fd_, nullptr, nullptr));
      }
    });
  }
  ~HangUpXServer() {
    thread_ = {};
    if (display_ >= 0) close(fd_);
  }
  HangUpXServer(const HangUpXServer&) = delete;
  HangUpXServer& operator=(const HangUpXServer&) = delete;
  [[nodiscard]] int display() const { return display_; }

 private:
  int fd_ = -1, display_ = -1;
  std::jthread thread_;
};

// Without --headless on a machine whose display cannot show the view (none named, none where it
// points, or one that refuses the client), the daemon warns once, before the D/A opens, and runs
// headless on its file-backed capture; Qt never gets to abort it (exit 134).
TEST(Daemon, WithoutAUsableDisplayItRunsHeadlessWithOneWarning) {
  const std::string flight = flightBundle();
  int absent = 99;
  while (std::filesystem::exists("/tmp/.X11-unix/X" + std::to_string(absent))) ++absent;
  HangUpXServer refusing;
  ASSERT_GE(refusing.display(), 0) << "no free port for the fake X server";
  struct Case {
    std::string name;
    std::vector<std::string> env;  ///< `env` arguments before the daemon's command line
    std::string reason;            ///< in the warning
  };
  const std::vector<Case> cases = {
      {"unset", {"-u", "DISPLAY", "-u", "WAYLAND_DISPLAY"}, "DISPLAY and WAYLAND_DISPLAY are not set"},
      {"nowhere", {"-u", "WAYLAND_DISPLAY", "DISPLAY=:" + std::to_string(absent)}, "no X server"},
      {"refused",
       {"-u", "WAYLAND_DISPLAY", "DISPLAY=127.0.0.1:" + std::to_string(refusing.display())},
       "cannot open a window"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string dir = scratchDir("daemon_no_display_" + c.name);
    const std::string socket = dir + "/ctl.sock", log = dir + "/run.log", dac = dir + "/dac.csv";
    std::vector<std::string> argv{"env", "-u", "QT_QPA_PLATFORM"};
    argv.insert(argv.end(), c.env.begin(), c.env.end());
    for (const std::string& a :
         {monoaltBinary(), std::string("run"), std::string("--from-bundle"), flight, std::string("--socket"), socket,
          std::string("--set"), std::string("dac.kind=csv"), std::string("--set"), "dac.csv_path=" + dac,
          std::string("--set"), std::string("gps.source=nmea_log")}) {
      argv.push_back(a);
    }
    ChildProcess daemon(argv, log);
    const std::string status =
        waitStatus(socket, 15.0, [](const std::string& s) { return s.find("down: up") != std::string::npos; });
    EXPECT_NE(status.find("down: up"), std::string::npos) << status << readFile(log);
    EXPECT_EQ(ctl(socket, "manual").output, "OK MANUAL\n");
    daemon.signal(SIGTERM);
    const int code = daemon.wait(15.0);
    EXPECT_EQ(code, 0) << "134 is SIGABRT (Qt)\n" << readFile(log);
    const std::string text = readFile(log);
    std::size_t warnings = 0;
    for (const std::string& line : splitLines(text)) {
      if (line.find("monoalt: warning: no operator view") == std::string::npos) continue;
      ++warnings;
      EXPECT_NE(line.find(c.reason), std::string::npos) << line;
      EXPECT_NE(line.find("running headless"), std::string::npos) << line;
    }
    EXPECT_EQ(warnings, 1U) << text;
    // Decided before the D/A opened (its first write follows the control socket's creation).
    EXPECT_LT(text.find("no operator view"), text.find("control socket")) << text;
    EXPECT_NE(text.find("down: "), std::string::npos) << text;
    const auto rows = readDac(dac);
    EXPECT_GT(rows.size(), 10U);
  }
}

// The check does not send a machine that can show the view headless: Qt's offscreen platform
// (no display needed) opens it, with no warning.
TEST(Daemon, WhereAWindowCanOpenTheViewOpens) {
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_offscreen_view");
  const std::string socket = dir + "/ctl.sock", log = dir + "/run.log";
  ChildProcess daemon({"env", "-u", "DISPLAY", "-u", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM=offscreen", monoaltBinary(),
                       "run", "--from-bundle", flight, "--socket", socket, "--set", "dac.kind=csv", "--set",
                       "dac.csv_path=" + dir + "/dac.csv", "--set", "gps.source=nmea_log"},
                      log);
  const std::string status =
      waitStatus(socket, 15.0, [](const std::string& s) { return s.find("down: up") != std::string::npos; });
  EXPECT_NE(status.find("down: up"), std::string::npos) << status << readFile(log);
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(15.0), 0) << readFile(log);
  const std::string text = readFile(log);
  EXPECT_EQ(text.find("no operator view"), std::string::npos) << text;
  EXPECT_NE(text.find("or key 'a' in the view"), std::string::npos) << text;
}

TEST(Daemon, RefusesAutoWithoutGpsFix) {
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_no_gps");
  const std::string socket = dir + "/ctl.sock", log = dir + "/run.log";
  ChildProcess daemon({monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--socket", socket, "--set",
                       "dac.kind=csv", "--set", "dac.csv_path=" + dir + "/dac.csv", "--set", "gps.host=127.0.0.1",
                       "--set", "gps.port=" + std::to_string(freeLoopbackPort())},
                      log);
  // No GPS: the playback waits for its first fix, and says so.
  const std::string status =
      waitStatus(socket, 10.0, [](const std::string& s) { return s.find("gps: lost") != std::string::npos; });
  EXPECT_NE(status.find("gps: lost"), std::string::npos) << status;
  EXPECT_NE(status.find("down: DOWN, 0.000 fps, 0 frames"), std::string::npos) << status;
  EXPECT_NE(status.find("  down camera: playback waits for the first fix from gpsd://127.0.0.1:"), std::string::npos)
      << status;
  const CommandResult go = ctl(socket, "auto");
  EXPECT_EQ(go.exit_code, 1);
  EXPECT_EQ(go.output.rfind("REFUSED: no GPS fix", 0), 0U) << go.output;
  daemon.signal(SIGINT);
  EXPECT_EQ(daemon.wait(10.0), 0) << readFile(log);
  const auto rows = readDac(dir + "/dac.csv");
  ASSERT_FALSE(rows.empty());
  for (const auto& r : rows) {
    EXPECT_EQ(r.mode, "MANUAL");
    EXPECT_EQ(r.pitch_v, 2.5);
  }
}

TEST(Daemon, BadConfigValueIsOneLineNamingTheKey) {
  const CommandResult r = runMonoalt("run --headless --set dac.kind=serial");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("key 'dac.kind'"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace monoalt::test
