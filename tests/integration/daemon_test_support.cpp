// The daemon's integration tests' shared helpers (daemon_test_support.hpp).
#include "daemon_test_support.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <regex>
#include <sstream>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include "support/test_data.hpp"

namespace monoalt::test {

using namespace std::chrono_literals;

const std::string& flightBundle() {
  static const std::string dir = [] {
    const std::string d =
        scratchDir(std::string("daemon_flight_") + ::testing::UnitTest::GetInstance()->current_test_info()->name()) +
        "/flight";
    const CommandResult r =
        runMonoalt("simulate --quiet --texture '" + dataPath("textures/aerial_construction_roads_1.jpg") + "' --out '" +
                   d + "' --altitude 30 --speed 12 --duration 12 --seed 11 --codec h264");
    EXPECT_EQ(r.exit_code, 0) << r.output;
    return d;
  }();
  return dir;
}

bool tcpAccepts(int port) {
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const bool ok = connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  close(s);
  return ok;
}

CommandResult ctl(const std::string& socket, const std::string& request) {
  return runMonoalt("ctl --socket '" + socket + "' " + request);
}

double statusNumber(const std::string& text, const std::string& pattern) {
  std::smatch m;
  if (std::regex_search(text, m, std::regex(pattern))) return std::stod(m[1].str());
  return NAN;
}

std::vector<DacRow> readDac(const std::string& path) {
  std::vector<DacRow> rows;
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "utc,mode,pitch_v,roll_v");
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    DacRow r{};
    std::string utc, pitch, roll;
    std::getline(ss, utc, ',');
    std::getline(ss, r.mode, ',');
    std::getline(ss, pitch, ',');
    std::getline(ss, roll, ',');
    r.utc_s = std::stod(utc);
    r.pitch_v = std::stod(pitch);
    r.roll_v = std::stod(roll);
    rows.push_back(r);
  }
  return rows;
}

double logUtc(const std::string& log, const std::string& after, const std::string& pattern) {
  std::size_t from = after.empty() ? 0 : log.find(after);
  if (from == std::string::npos) return NAN;
  std::smatch m;
  const std::string rest = log.substr(from);
  if (std::regex_search(rest, m, std::regex(pattern + R"([^\n]*\(utc ([0-9.]+)\))"))) return std::stod(m[1].str());
  return NAN;
}

CommandResult autoOnceTheLogHasAFix(const std::string& socket, const std::string& log) {
  const std::string ready = waitStatus(socket, 10.0, [](const std::string& s) {
    return s.find("gps: fix") != std::string::npos && statusNumber(s, R"(age ([-0-9.]+) s)") < 0.3;
  });
  EXPECT_NE(ready.find("gps: fix"), std::string::npos) << ready << readFile(log);
  if (ready.find("gps: fix") == std::string::npos) return {};
  CommandResult go = ctl(socket, "auto");
  for (int i = 0; i < 10 && go.output.find("REFUSED: no valid altitude") == 0; ++i) {
    std::this_thread::sleep_for(200ms);
    go = ctl(socket, "auto");
  }
  return go;
}

std::unique_ptr<ChildProcess> startGpsfake(const std::string& nmea, int port, const std::string& log,
                                           const std::string& cycle_s) {
  auto fake = std::make_unique<ChildProcess>(
      std::vector<std::string>{"gpsfake", "-1", "-q", "-c", cycle_s, "-P", std::to_string(port), nmea}, log);
  for (int i = 0; i < 100 && !tcpAccepts(port); ++i) std::this_thread::sleep_for(100ms);
  EXPECT_TRUE(tcpAccepts(port)) << readFile(log);
  if (!tcpAccepts(port)) return nullptr;
  return fake;
}

std::vector<std::string> gpsfakeDaemon(const std::string& flight, const std::string& dir, int port) {
  return {monoaltBinary(),
          "run",
          "--headless",
          "--from-bundle",
          flight,
          "--record",
          dir + "/rec",
          "--socket",
          dir + "/ctl.sock",
          "--set",
          "dac.kind=csv",
          "--set",
          "dac.csv_path=" + dir + "/dac.csv",
          "--set",
          "gps.host=127.0.0.1",
          "--set",
          "gps.port=" + std::to_string(port)};
}

std::size_t expectNeutralManualBetween(const std::vector<DacRow>& rows, double from_utc_s, double until_utc_s) {
  std::size_t n = 0;
  for (const DacRow& r : rows) {
    EXPECT_GE(r.pitch_v, 0.004);
    EXPECT_LE(r.pitch_v, 4.996);
    EXPECT_GE(r.roll_v, 0.004);
    EXPECT_LE(r.roll_v, 4.996);
    if (r.utc_s <= from_utc_s || r.utc_s >= until_utc_s) continue;
    EXPECT_EQ(r.mode, "MANUAL") << "at utc " << std::fixed << r.utc_s;
    EXPECT_EQ(r.pitch_v, 2.5) << "at utc " << std::fixed << r.utc_s;
    EXPECT_EQ(r.roll_v, 2.5) << "at utc " << std::fixed << r.utc_s;
    ++n;
  }
  return n;
}

}  // namespace monoalt::test
