// D/A sinks: clamping to the legal range, neutral on close, the CSV format, comedi's error paths
// on a machine without a card, and the factory that picks a sink from a DacConfig.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <thread>
#include <utility>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include "monoalt/dac/analog_sink.hpp"
#include "monoalt/dac/open_analog_sink.hpp"
#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::dac {
namespace {

using control::Mode;

struct Row {
  double in_v;
  double out_v;
};

TEST(AnalogSink, EveryWrittenValueIsClampedToTheLegalRange) {
  const std::string dir = test::scratchDir("dac_clamp");
  CsvAnalogSink sink(dir + "/dac.csv");
  const double inf = std::numeric_limits<double>::infinity();
  const Row rows[] = {{2.5, 2.5},   {0.004, 0.004}, {4.996, 4.996}, {0.0, 0.004},  {-3.0, 0.004},
                      {5.0, 4.996}, {12.0, 4.996},  {inf, 4.996},   {-inf, 0.004}, {core::kNaN, 2.5}};
  for (const Row& r : rows) {
    const AnalogSample s = sink.write(1.0, Mode::automatic, r.in_v, r.in_v);
    EXPECT_DOUBLE_EQ(s.pitch_v, r.out_v) << "in " << r.in_v;
    EXPECT_DOUBLE_EQ(s.roll_v, r.out_v) << "in " << r.in_v;
  }
  sink.close(2.0);
  auto cols = test::readCsvColumns(dir + "/dac.csv");
  ASSERT_EQ(cols["pitch_v"].size(), std::size(rows) + 1);  // + the neutral row of close()
  for (std::size_t i = 0; i < std::size(rows); ++i) {
    EXPECT_NEAR(cols["pitch_v"][i], rows[i].out_v, 5e-4);
    EXPECT_NEAR(cols["roll_v"][i], rows[i].out_v, 5e-4);
  }
}

TEST(AnalogSink, CsvHasTheSpecHeaderAndEndsNeutralWhenDestroyed) {
  const std::string dir = test::scratchDir("dac_csv");
  {
    CsvAnalogSink sink(dir + "/dac.csv");
    sink.write(1780000000.5, Mode::automatic, 4.1, 0.9);
  }
  const std::string text = test::readFile(dir + "/dac.csv");
  EXPECT_EQ(text.substr(0, text.find('\n')), "utc,mode,pitch_v,roll_v");
  EXPECT_NE(text.find("1780000000.500000,AUTO,4.100,0.900\n"), std::string::npos) << text;
  const std::string last = text.substr(text.rfind('\n', text.size() - 2) + 1);
  EXPECT_EQ(last.substr(last.find(',')), ",MANUAL,2.500,2.500\n") << text;
}

TEST(AnalogSink, RowsAreOnDiskBeforeTheSinkCloses) {
  const std::string dir = test::scratchDir("dac_flush");
  CsvAnalogSink sink(dir + "/dac.csv");
  sink.write(1.0, Mode::automatic, 3.0, 2.0);
  const std::string text = test::readFile(dir + "/dac.csv");  // while still open
  EXPECT_NE(text.find("1.000000,AUTO,3.000,2.000\n"), std::string::npos) << text;
}

TEST(AnalogSink, WritesAfterCloseAreIgnoredAndCloseIsIdempotent) {
  const std::string dir = test::scratchDir("dac_close");
  CsvAnalogSink sink(dir + "/dac.csv");
  sink.close(1.0);
  sink.close(2.0);
  const AnalogSample s = sink.write(3.0, Mode::automatic, 4.9, 4.9);
  EXPECT_DOUBLE_EQ(s.pitch_v, 2.5);
  EXPECT_TRUE(sink.closed());
  EXPECT_EQ(test::readCsvColumns(dir + "/dac.csv")["pitch_v"].size(), 1U);
}

TEST(AnalogSink, CsvInAMissingDirectoryNamesThePath) {
  try {
    CsvAnalogSink sink("/nonexistent-dir/dac.csv");
    FAIL() << "expected DacError";
  } catch (const DacError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-dir/dac.csv"), std::string::npos) << e.what();
  }
}

std::string comediError(const ComediParams& p) {
  try {
    ComediAnalogSink sink(p);
  } catch (const DacError& e) {
    return e.what();
  }
  return {};
}

TEST(ComediAnalogSink, MissingDeviceGivesOneLineNamingIt) {
  const std::string what = comediError({"/dev/comedi99", 0, 1});
  ASSERT_FALSE(what.empty()) << "a missing /dev/comedi99 opened?";
  EXPECT_EQ(what.rfind("/dev/comedi99: ", 0), 0U) << what;
  EXPECT_EQ(what.find('\n'), std::string::npos) << what;
}

TEST(ComediAnalogSink, ANonComediFileIsRefusedWithItsName) {
  for (const char* path : {"/dev/null", "/etc/hostname"}) {
    const std::string what = comediError({path, 0, 1});
    ASSERT_FALSE(what.empty()) << path << " accepted as a comedi device";
    EXPECT_EQ(what.rfind(std::string(path) + ": ", 0), 0U) << what;
  }
}

TEST(ComediDigitalInput, MissingDeviceGivesOneLineNamingIt) {
  try {
    ComediDigitalInput in("/dev/comedi99", 0);
    FAIL() << "expected DacError";
  } catch (const DacError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("/dev/comedi99: ", 0), 0U) << e.what();
  }
}

std::string factoryError(const DacConfig& c) {
  try {
    (void)openAnalogSink(c);
  } catch (const DacError& e) {
    return e.what();
  }
  return {};
}

TEST(OpenAnalogSink, ACsvConfigWritesItsFile) {
  const std::string dir = test::scratchDir("dac_factory_csv");
  DacConfig c;
  c.kind = DacKind::csv;
  c.device = "/dev/comedi99";  // not used by a CSV sink
  c.csv_path = dir + "/dac.csv";
  auto sink = openAnalogSink(c);
  EXPECT_EQ(sink->describe(), "csv:" + c.csv_path);
  sink->write(1.0, Mode::automatic, 3.0, 2.0);
  sink.reset();
  auto cols = test::readCsvColumns(c.csv_path);
  ASSERT_EQ(cols["pitch_v"].size(), 2U);  // the write, then neutral on close
  EXPECT_DOUBLE_EQ(cols["pitch_v"][0], 3.0);
}

TEST(OpenAnalogSink, ACsvConfigWithoutAPathSaysWhichKeyIsMissing) {
  DacConfig c;
  c.kind = DacKind::csv;
  EXPECT_EQ(factoryError(c), "dac.csv_path: required with dac.kind: csv");
}

TEST(OpenAnalogSink, AComediConfigOpensTheCardItNames) {
  DacConfig c;
  c.device = "/dev/comedi99";
  EXPECT_EQ(factoryError(c), comediError({"/dev/comedi99", 0, 1}));
  EXPECT_EQ(factoryError(c).rfind("/dev/comedi99: no such comedi device", 0), 0U) << factoryError(c);
}

TEST(OpenModeInput, OnlyAComediCardWithALineHasOne) {
  DacConfig c;
  c.device = "/dev/comedi99";
  EXPECT_FALSE(c.hasModeInput());
  EXPECT_EQ(openModeInput(c), nullptr);
  c.kind = DacKind::csv;
  c.mode_input_channel = 3;
  EXPECT_FALSE(c.hasModeInput());
  EXPECT_EQ(openModeInput(c), nullptr);
  c.kind = DacKind::comedi;
  ASSERT_TRUE(c.hasModeInput());
  try {
    (void)openModeInput(c);
    FAIL() << "expected DacError";
  } catch (const DacError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("/dev/comedi99: ", 0), 0U) << e.what();
  }
}

}  // namespace
}  // namespace monoalt::dac

namespace monoalt::dac {
namespace {

volatile int g_depth_limit = std::numeric_limits<int>::max();

[[gnu::noinline]] int deepRecursion(int n) {
  volatile char frame[1024];
  frame[0] = static_cast<char>(n);
  if (n > g_depth_limit) return 0;
  return deepRecursion(n + 1) + frame[0];
}

/// Runs a child process that arms a CSV sink in AUTO and overflows the stack of a second thread
/// (which first took its fatal-signal stack when `own_stack`); returns the CSV's last line and how
/// the child ended.
std::pair<std::string, int> overflowInAThread(const std::string& csv, bool own_stack) {
  const pid_t pid = fork();
  if (pid == 0) {
    rlimit no_core{0, 0};
    setrlimit(RLIMIT_CORE, &no_core);
    CsvAnalogSink sink(csv);
    sink.write(1.0, Mode::automatic, 3.1, 1.9);
    armFatalSignalNeutral(sink);
    std::thread worker([own_stack] {
      if (own_stack) useFatalSignalStack();
      deepRecursion(0);
    });
    worker.join();
    _exit(0);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  const std::vector<std::string> lines = test::splitLines(test::readFile(csv));
  std::string last;
  for (const std::string& l : lines) {
    if (!l.empty()) last = l;
  }
  return {last, WIFSIGNALED(status) ? WTERMSIG(status) : -WEXITSTATUS(status)};
}

TEST(FatalSignal, AStackOverflowInAnyThreadStillDrivesTheOutputsNeutral) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "the sanitizers handle stack overflows themselves";
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
  GTEST_SKIP() << "the sanitizers handle stack overflows themselves";
#endif
#endif
  const std::string dir = test::scratchDir("dac_stack_overflow");
  const auto [last, signal] = overflowInAThread(dir + "/with.csv", true);
  EXPECT_EQ(signal, SIGSEGV);
  EXPECT_EQ(last, "1.000000,MANUAL,2.500,2.500");
  // The same overflow on a thread without a stack of its own: the handler cannot run, the AUTO
  // row stays the last. The daemon gives every thread its stack.
  const auto [unprotected, signal2] = overflowInAThread(dir + "/without.csv", false);
  EXPECT_EQ(signal2, SIGSEGV);
  EXPECT_EQ(unprotected, "1.000000,AUTO,3.100,1.900");
}

}  // namespace
}  // namespace monoalt::dac
