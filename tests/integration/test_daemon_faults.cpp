// The daemon's faults in AUTO: fatal signals, stalled or vanished sources, D/A writes that fail or hang, a full disk.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <regex>
#include <thread>

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include "daemon_test_support.hpp"
#include "support/test_data.hpp"

namespace monoalt::test {
namespace {

using namespace std::chrono_literals;

// A crash while the D/A is open (a fault in any thread, an abort) leaves both outputs neutral:
// the fatal-signal handler writes 2.5 V on the already-open D/A, then the process dies of the
// signal as it would without it. In AUTO 10 m under the target the pitch output is not neutral,
// so the neutral last row is the handler's.
TEST(Daemon, AFatalSignalInAutoDrivesBothOutputsNeutralThenDiesOfIt) {
  const std::string flight = flightBundle();
  const rlimit no_core{0, 0};  // the daemons started below inherit it: no core files from them
  ASSERT_EQ(setrlimit(RLIMIT_CORE, &no_core), 0);
  for (const int sig : {SIGABRT, SIGSEGV}) {
    SCOPED_TRACE(strsignal(sig));
    const std::string dir = scratchDir("daemon_fatal_signal_" + std::to_string(sig));
    const std::string socket = dir + "/ctl.sock", dac = dir + "/dac.csv", log = dir + "/run.log";
    ChildProcess daemon(
        {monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--socket", socket, "--set", "dac.kind=csv",
         "--set", "dac.csv_path=" + dac, "--set", "gps.source=nmea_log", "--set", "control.target_altitude_m=40"},
        log);
    const CommandResult go = autoOnceTheLogHasAFix(socket, log);
    ASSERT_EQ(go.output, "OK AUTO\n") << readFile(log);
    const std::string in_auto = waitStatus(socket, 5.0, [](const std::string& s) {
      return s.find("mode: AUTO") != std::string::npos && s.find("pitch_v: 2.500") == std::string::npos;
    });
    ASSERT_EQ(in_auto.find("pitch_v: 2.500"), std::string::npos) << in_auto;
    daemon.signal(sig);
    EXPECT_EQ(daemon.wait(10.0), 128 + sig) << readFile(log);
    const std::vector<DacRow> rows = readDac(dac);
    ASSERT_GE(rows.size(), 2U);
    const DacRow& before = rows[rows.size() - 2];
    EXPECT_EQ(before.mode, "AUTO");
    EXPECT_NE(before.pitch_v, 2.5);
    const DacRow& last = rows.back();
    EXPECT_EQ(last.mode, "MANUAL");
    EXPECT_EQ(last.pitch_v, 2.5);
    EXPECT_EQ(last.roll_v, 2.5);
    EXPECT_EQ(last.utc_s, before.utc_s);  // at the time of the last sample written
    // Not the SIGTERM path: that one logs its stop.
    EXPECT_EQ(readFile(log).find("stopped: outputs neutral"), std::string::npos);
  }
}

// A file source that stalls (its downward frames pause for 3 s from 6 s in, as a decoder or disk
// that hangs would) raises the downward camera's alarm after capture.stall_alarm_s, shows it DOWN,
// and, with no frames, the pitch goes neutral as for a lost camera; the next frame clears it.
// Recorded with --record DIR/{utc}, as docs/monoalt.service does: a directory named by the start.
TEST(Daemon, AStalledFileSourceRaisesItsCameraAlarmAndTheFailsafeUntilFramesReturn) {
  const std::string dir = scratchDir("daemon_stalled_source");
  const std::string stalled = dir + "/flight", socket = dir + "/ctl.sock", log = dir + "/run.log";
  std::filesystem::copy(flightBundle(), stalled, std::filesystem::copy_options::recursive);
  constexpr int kStallFrame = 180;
  constexpr double kStall_s = 3.0;
  std::string csv;
  for (const std::string& line : splitLines(readFile(stalled + "/down.csv"))) {
    int frame = 0;
    double utc_s = 0;
    if (std::sscanf(line.c_str(), "%d,%lf", &frame, &utc_s) != 2) {
      csv += line + "\n";
      continue;
    }
    char row[64];
    std::snprintf(row, sizeof row, "%d,%.6f\n", frame, frame >= kStallFrame ? utc_s + kStall_s : utc_s);
    csv += row;
  }
  writeFile(stalled + "/down.csv", csv);
  ChildProcess daemon(
      {monoaltBinary(), "run", "--headless", "--from-bundle", stalled, "--record", dir + "/flights/{utc}", "--socket",
       socket, "--set", "dac.kind=csv", "--set", "dac.csv_path=" + dir + "/dac.csv", "--set", "gps.source=nmea_log"},
      log);
  const std::string ready = waitStatus(socket, 10.0, [](const std::string& s) {
    return s.find("gps: fix") != std::string::npos && statusNumber(s, R"(age ([-0-9.]+) s)") < 0.3;
  });
  ASSERT_NE(ready.find("gps: fix"), std::string::npos) << ready << readFile(log);
  EXPECT_TRUE(std::regex_search(ready, std::regex("recording: " + dir + R"(/flights/20[0-9]{6}T[0-9]{6}Z\n)")))
      << ready;
  CommandResult go = ctl(socket, "auto");
  for (int i = 0; i < 10 && go.output.find("REFUSED: no valid altitude") == 0; ++i) {
    std::this_thread::sleep_for(200ms);
    go = ctl(socket, "auto");
  }
  ASSERT_EQ(go.output, "OK AUTO\n") << readFile(log);
  const std::string alarm = "no frame for more than 1.000 s (capture.stall_alarm_s)";
  const std::string during =
      waitStatus(socket, 12.0, [&](const std::string& s) { return s.find(alarm) != std::string::npos; });
  ASSERT_NE(during.find(alarm), std::string::npos) << during << readFile(log);
  EXPECT_NE(during.find("  down camera: file:" + stalled + "/down.mkv (real time): " + alarm), std::string::npos)
      << during;
  EXPECT_NE(during.find("down: DOWN"), std::string::npos) << during;
  EXPECT_NE(during.find("mode: AUTO"), std::string::npos) << during;
  EXPECT_NE(during.find("pitch_v: 2.500 (failsafe)"), std::string::npos) << during;
  const std::string after = waitStatus(socket, 5.0, [&](const std::string& s) {
    return s.find("down: up") != std::string::npos && s.find(alarm) == std::string::npos;
  });
  EXPECT_NE(after.find("down: up"), std::string::npos) << after << readFile(log);
  EXPECT_EQ(after.find(alarm), std::string::npos) << after;
  daemon.signal(SIGTERM);
  ASSERT_EQ(daemon.wait(20.0), 0) << readFile(log);
  const std::string text = readFile(log);
  EXPECT_NE(text.find("ALARM down camera: file:" + stalled + "/down.mkv (real time): " + alarm), std::string::npos)
      << text;
  EXPECT_NE(text.find("alarm cleared down camera"), std::string::npos) << text;
  EXPECT_EQ(text.find("ALARM forward camera"), std::string::npos) << text;  // the forward video played on
}

/// Starts `argv` with RLIMIT_FSIZE at `limit` bytes and SIGXFSZ at its default (as from a shell
/// with `ulimit -f`: monoalt ignores it itself, so that a write past the limit fails with EFBIG,
/// as one on a full disk fails with ENOSPC); the test process keeps its own.
std::unique_ptr<ChildProcess> startWithFileSizeLimit(const std::vector<std::string>& argv, const std::string& log,
                                                     rlim_t limit) {
  rlimit saved{};
  EXPECT_EQ(getrlimit(RLIMIT_FSIZE, &saved), 0);
  const rlimit limited{limit, saved.rlim_max};
  auto* const saved_xfsz = std::signal(SIGXFSZ, SIG_DFL);
  EXPECT_EQ(setrlimit(RLIMIT_FSIZE, &limited), 0);
  auto child = std::make_unique<ChildProcess>(argv, log);
  setrlimit(RLIMIT_FSIZE, &saved);
  std::signal(SIGXFSZ, saved_xfsz);
  return child;
}

/// `monoalt replay` of a recording made by a daemon that did not stop cleanly: it must exit 0 with
/// one altitude row per frame of the recording's down.csv (at least `min_frames`); the number of rows.
std::size_t expectReplaysWhole(const std::string& rec, const std::string& out, std::size_t min_frames) {
  const CommandResult rep = runMonoalt("replay --quiet --no-plot '" + rec + "' --out '" + out + "'");
  EXPECT_EQ(rep.exit_code, 0) << rep.output;
  // FFmpeg's word on the cut file ("File ended prematurely") in monoalt's format, as every line.
  for (const std::string& line : splitLines(rep.err)) EXPECT_EQ(line.rfind("monoalt: ", 0), 0U) << line;
  auto recorded = readCsvColumns(rec + "/down.csv");
  auto replayed = readCsvColumns(out + "/altitude.csv");
  EXPECT_GE(recorded["utc"].size(), min_frames);
  EXPECT_EQ(replayed["utc"].size(), recorded["utc"].size());
  EXPECT_EQ(replayed["utc"], recorded["utc"]);
  std::size_t valid = 0;
  for (const double v : replayed["valid"]) valid += v == 1.0 ? 1 : 0;
  EXPECT_GE(valid, recorded["utc"].size() * 9 / 10) << "the replayed pairs";
  return replayed["utc"].size();
}

// SIGKILL while recording (no chance to close anything): the bundle replays up to the kill, every
// frame its down.csv lists.
TEST(Daemon, SigkillDuringRecordLeavesABundleThatReplaysUpToTheKill) {
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_sigkill_record");
  const std::string socket = dir + "/ctl.sock", rec = dir + "/rec", log = dir + "/run.log";
  ChildProcess daemon(
      {monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--record", rec, "--socket", socket, "--set",
       "dac.kind=csv", "--set", "dac.csv_path=" + dir + "/dac.csv", "--set", "gps.source=nmea_log"},
      log);
  ASSERT_EQ(autoOnceTheLogHasAFix(socket, log).output, "OK AUTO\n") << readFile(log);
  std::this_thread::sleep_for(3s);
  daemon.signal(SIGKILL);
  EXPECT_EQ(daemon.wait(10.0), 128 + SIGKILL);
  const std::size_t frames = expectReplaysWhole(rec, dir + "/replay", 90);
  std::printf("[ daemon   ] SIGKILL after %zu recorded frames: replayed all of them\n", frames);
}

// The disk fills up during --record (each file limited to 20 MB with RLIMIT_FSIZE, as a full disk
// refuses the next write: EFBIG instead of ENOSPC, SIGXFSZ ignored): the recording stops with an
// alarm, the control goes on in AUTO, and what was recorded replays.
TEST(Daemon, ADiskFullDuringRecordStopsTheRecordingWithAnAlarmAndControlGoesOn) {
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_disk_full");
  const std::string socket = dir + "/ctl.sock", rec = dir + "/rec", log = dir + "/run.log", dac = dir + "/dac.csv";
  auto daemon_process = startWithFileSizeLimit(
      {monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--record", rec, "--socket", socket, "--set",
       "dac.kind=csv", "--set", "dac.csv_path=" + dac, "--set", "gps.source=nmea_log"},
      log, 20 << 20);
  ChildProcess& daemon = *daemon_process;
  ASSERT_EQ(autoOnceTheLogHasAFix(socket, log).output, "OK AUTO\n") << readFile(log);
  const std::string full =
      waitStatus(socket, 12.0, [](const std::string& s) { return s.find("  recording: ") != std::string::npos; });
  ASSERT_NE(full.find("  recording: "), std::string::npos) << full << readFile(log);
  EXPECT_NE(full.find("File too large"), std::string::npos) << full;
  EXPECT_NE(full.find("recording stopped"), std::string::npos) << full;
  std::this_thread::sleep_for(2s);
  const std::string later = ctl(socket, "status").output;
  EXPECT_NE(later.find("mode: AUTO"), std::string::npos) << later;  // control goes on
  EXPECT_LT(statusNumber(later, R"(age ([-0-9.]+) s)"), 0.3) << later;
  EXPECT_EQ(later.find("pitch_v: 2.500"), std::string::npos) << later;
  daemon.signal(SIGTERM);
  ASSERT_EQ(daemon.wait(20.0), 0) << readFile(log);
  const std::string text = readFile(log);
  EXPECT_NE(text.find("ALARM recording: "), std::string::npos) << text;
  // The D/A rows went on after the recording stopped (the D/A CSV is far below the limit).
  const std::vector<DacRow> rows = readDac(dac);
  const double t_full = logUtc(text, "", "ALARM recording:");
  ASSERT_TRUE(std::isfinite(t_full)) << text;
  std::size_t auto_after = 0;
  for (const DacRow& r : rows) auto_after += r.mode == "AUTO" && r.utc_s > t_full + 1.0 ? 1 : 0;
  EXPECT_GT(auto_after, 50U);
  const std::size_t frames = expectReplaysWhole(rec, dir + "/replay", 30);
  std::printf("[ daemon   ] disk full after %zu recorded frames: replayed all of them\n", frames);
}

// D/A writes that fail in AUTO (the CSV D/A's file at its size limit, 16 kB, about 9 s of rows):
// the D/A alarm, MANUAL at once, the D/A reopened (the CSV starts again, empty); AUTO is not
// resumed by the reopen, and MANUAL is answered all along.
TEST(Daemon, DacWritesThatFailInAutoForceManualAndTheDacIsReopened) {
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_dac_write_fails");
  const std::string socket = dir + "/ctl.sock", log = dir + "/run.log", dac = dir + "/dac.csv";
  auto daemon =
      startWithFileSizeLimit({monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--socket", socket,
                              "--set", "dac.kind=csv", "--set", "dac.csv_path=" + dac, "--set", "gps.source=nmea_log"},
                             log, 16 << 10);
  ASSERT_EQ(autoOnceTheLogHasAFix(socket, log).output, "OK AUTO\n") << readFile(log);
  // The reopen follows on the next control tick (the CSV opens again): the status keeps the count
  // and the error. Between the failed write and that tick the status says FAILED, and a slow
  // machine (TSan) can ask just then: wait for the reopen itself.
  const std::string failed = waitStatus(socket, 12.0, [](const std::string& s) {
    return s.find(" failed writes, the last: ") != std::string::npos && s.find("dac: ok") != std::string::npos;
  });
  ASSERT_NE(failed.find(" failed writes, the last: " + dac + ": D/A CSV write failed: File too large"),
            std::string::npos)
      << failed << readFile(log);
  EXPECT_NE(failed.find("dac: ok"), std::string::npos) << failed;       // reopened
  EXPECT_NE(failed.find("mode: MANUAL"), std::string::npos) << failed;  // and not resumed
  EXPECT_NE(failed.find("pitch_v: 2.500"), std::string::npos) << failed;
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(ctl(socket, "manual").output, "OK MANUAL\n");
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
  std::this_thread::sleep_for(500ms);
  EXPECT_NE(ctl(socket, "status").output.find("mode: MANUAL"), std::string::npos);
  daemon->signal(SIGTERM);
  ASSERT_EQ(daemon->wait(20.0), 0) << readFile(log);
  const std::string text = readFile(log);
  EXPECT_NE(text.find("ALARM dac: " + dac + ": "), std::string::npos) << text;
  EXPECT_NE(text.find("mode MANUAL (D/A failure)"), std::string::npos) << text;
  EXPECT_LT(text.find("mode AUTO"), text.find("ALARM dac: ")) << text;
  EXPECT_NE(text.find("alarm cleared dac"), std::string::npos) << text;
  // The reopened D/A's rows: MANUAL, neutral, within range; the last the exit's neutral.
  const std::vector<DacRow> rows = readDac(dac);
  ASSERT_FALSE(rows.empty());
  EXPECT_GT(expectNeutralManualBetween(rows, -INFINITY, INFINITY), 10U);
}

// A file source that fails and vanishes mid-flight, then comes back: its video cut short under the
// reader (truncated in place: "video ends at frame N"), then gone ("cannot read video file"), then
// put back. The camera's alarm and DOWN while it is out, the pitch neutral (AUTO stays: a camera
// comes back by itself); once back, the alarm clears and the source plays from the present, with
// no burst of the frames it missed (no queue drops).
TEST(Daemon, AFileSourceThatErrorsAndVanishesComesBackAtThePresent) {
  const std::string dir = scratchDir("daemon_source_vanishes");
  const std::string flight = dir + "/flight", socket = dir + "/ctl.sock", log = dir + "/run.log", rec = dir + "/rec";
  std::filesystem::copy(flightBundle(), flight, std::filesystem::copy_options::recursive);
  const std::string video = flight + "/down.mkv", keep = dir + "/down.mkv.orig";
  std::filesystem::copy_file(video, keep);
  ChildProcess daemon(
      {monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--record", rec, "--socket", socket, "--set",
       "dac.kind=csv", "--set", "dac.csv_path=" + dir + "/dac.csv", "--set", "gps.source=nmea_log"},
      log);
  ASSERT_EQ(autoOnceTheLogHasAFix(socket, log).output, "OK AUTO\n") << readFile(log);
  // Cut to its first half under the open reader (about 6 s of the 12), then gone.
  std::filesystem::resize_file(video, std::filesystem::file_size(keep) / 2);
  const std::string errored =
      waitStatus(socket, 10.0, [](const std::string& s) { return s.find("video ends at frame") != std::string::npos; });
  ASSERT_NE(errored.find("  down camera: " + video + ": video ends at frame"), std::string::npos)
      << errored << readFile(log);
  EXPECT_NE(errored.find("down: DOWN"), std::string::npos) << errored;
  std::filesystem::remove(video);
  const std::string gone = waitStatus(
      socket, 3.0, [](const std::string& s) { return s.find("cannot read video file") != std::string::npos; });
  ASSERT_NE(gone.find("  down camera: " + video + ": cannot read video file; retrying every 1 s"), std::string::npos)
      << gone;
  EXPECT_NE(gone.find("mode: AUTO"), std::string::npos) << gone;
  EXPECT_NE(gone.find("pitch_v: 2.500 (failsafe)"), std::string::npos) << gone;
  const double t_back = statusNumber(ctl(socket, "status").output, R"(utc: ([0-9.]+))");
  std::filesystem::copy_file(keep, video);
  const std::string back = waitStatus(socket, 4.0, [](const std::string& s) {
    return s.find("down: up") != std::string::npos && s.find("  down camera: ") == std::string::npos &&
           statusNumber(s, R"(age ([-0-9.]+) s)") < 0.3;
  });
  EXPECT_NE(back.find("down: up"), std::string::npos) << back << readFile(log);
  EXPECT_EQ(back.find("  down camera: "), std::string::npos) << back;
  EXPECT_LT(statusNumber(back, R"(age ([-0-9.]+) s)"), 0.3) << back;
  EXPECT_NE(back.find("mode: AUTO"), std::string::npos) << back;
  // The law again, not the failsafe (near the target the law itself gives 2.500 V).
  EXPECT_EQ(back.find("pitch_v: 2.500 (failsafe)"), std::string::npos) << back;
  daemon.signal(SIGTERM);
  ASSERT_EQ(daemon.wait(20.0), 0) << readFile(log);
  const std::string text = readFile(log);
  // No burst: the outage's frames (about 30) played at once into the 4-frame queue drop most. A
  // quiet machine drops none; one loaded by other builds (load 5 on 2 cores) a frame or two.
  std::size_t drops = 0;
  for (const std::string& line : splitLines(text))
    drops += line.find("oldest queued frame dropped") != std::string::npos;
  EXPECT_LE(drops, 3U) << text;
  EXPECT_EQ(text.find("is not after the last one"), std::string::npos) << text;
  // The recording: the frames before the cut, then a gap, then frames from the present on.
  auto recorded = readCsvColumns(rec + "/down.csv");
  const std::vector<double>& utc = recorded["utc"];
  std::size_t gap = 0;
  for (std::size_t i = 1; i < utc.size(); ++i) {
    if (utc[i] - utc[i - 1] > 0.5) gap = i;
  }
  ASSERT_GT(gap, 0U) << "no gap in the recording";
  EXPECT_GE(utc[gap], t_back) << "frames of the outage came after it";
  EXPECT_LT(utc[gap], t_back + 2.5);
  expectReplaysWhole(rec, dir + "/replay", 150);
}

/// The read end of a FIFO with a 4 KiB buffer, drained by a thread while `draining` is set: a D/A
/// "device" whose writes block as soon as the test stops reading.
class StallingReader {
 public:
  explicit StallingReader(const std::string& path) {
    EXPECT_EQ(::mkfifo(path.c_str(), 0600), 0) << path;
    fd_ = ::open(path.c_str(), O_RDONLY | O_NONBLOCK);  // the writer's open then does not block
    EXPECT_GE(fd_, 0) << path;
    EXPECT_GT(::fcntl(fd_, F_SETPIPE_SZ, 4096), 0);
    thread_ = std::thread([this] {
      char buf[4096];
      while (!done_) {
        if (draining_) {
          const ssize_t n = ::read(fd_, buf, sizeof buf);
          if (n > 0) read_ += static_cast<std::size_t>(n);
        }
        std::this_thread::sleep_for(5ms);
      }
    });
  }
  ~StallingReader() {
    done_ = true;
    thread_.join();
    ::close(fd_);
  }
  StallingReader(const StallingReader&) = delete;
  StallingReader& operator=(const StallingReader&) = delete;
  void drain(bool on) { draining_ = on; }
  [[nodiscard]] std::size_t bytesRead() const { return read_; }

 private:
  int fd_ = -1;
  std::atomic<bool> draining_{true}, done_{false};
  std::atomic<std::size_t> read_{0};
  std::thread thread_;
};

// A D/A write that never returns (a driver or a USB device that hangs; here a FIFO nobody reads):
// the alarm says the outputs are frozen and to take over on the transmitter, the mode goes MANUAL
// and `ctl manual` still answers at once. When the write returns, the alarm clears. A stop while
// a write hangs does not hang: the daemon exits (1) within seconds, saying why.
TEST(Daemon, ADacWriteThatHangsRaisesItsAlarmGoesManualAndNeverHangsTheStop) {
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_dac_write_hangs");
  const std::string socket = dir + "/ctl.sock", log = dir + "/run.log", fifo = dir + "/dac.fifo";
  StallingReader reader(fifo);
  ChildProcess daemon({monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--socket", socket, "--set",
                       "dac.kind=csv", "--set", "dac.csv_path=" + fifo, "--set", "gps.source=nmea_log"},
                      log);
  ASSERT_EQ(autoOnceTheLogHasAFix(socket, log).output, "OK AUTO\n") << readFile(log);
  reader.drain(false);
  // The alarm is raised just before the mode goes MANUAL: wait for both.
  const std::string hung = waitStatus(socket, 15.0, [](const std::string& s) {
    return s.find("a write has not returned for") != std::string::npos && s.find("mode: MANUAL") != std::string::npos;
  });
  ASSERT_NE(hung.find("dac: csv:" + fifo + ": a write has not returned for"), std::string::npos)
      << hung << readFile(log);
  EXPECT_NE(hung.find("the outputs are frozen at their last voltages; take over on the transmitter"), std::string::npos)
      << hung;
  EXPECT_NE(hung.find("mode: MANUAL"), std::string::npos) << hung;
  // The whole ctl process, start to exit, as in the other tests (the socket's own answer is timed
  // to the millisecond in test_control_socket): the hung write holds no lock the answer needs.
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(ctl(socket, "manual").output, "OK MANUAL\n");
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
  const std::string refused = ctl(socket, "auto").output;
  EXPECT_EQ(refused.rfind("REFUSED", 0), 0U) << refused;

  reader.drain(true);  // the driver returns
  const std::string back = waitStatus(socket, 10.0, [](const std::string& s) {
    return s.find("a write has not returned") == std::string::npos && s.find("pitch_v: 2.500") != std::string::npos;
  });
  EXPECT_EQ(back.find("a write has not returned"), std::string::npos) << back << readFile(log);
  EXPECT_NE(back.find("mode: MANUAL"), std::string::npos) << back;

  reader.drain(false);  // hangs again, and the operator stops the daemon
  waitStatus(socket, 15.0,
             [](const std::string& s) { return s.find("a write has not returned for") != std::string::npos; });
  const auto stop0 = std::chrono::steady_clock::now();
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(10.0), 1) << readFile(log);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - stop0).count(), 5.0);
  const std::string text = readFile(log);
  EXPECT_NE(text.find("mode MANUAL (D/A write hangs)"), std::string::npos) << text;
  EXPECT_NE(text.find("alarm cleared dac"), std::string::npos) << text;
  EXPECT_NE(text.find("exiting without the neutral write, the outputs stay frozen"), std::string::npos) << text;
}

}  // namespace
}  // namespace monoalt::test
