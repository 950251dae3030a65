// readTextFile: the whole file, byte for byte, or one line "PATH: cannot read WHAT".
#include <gtest/gtest.h>

#include "support/process.hpp"
#include "support/test_data.hpp"

#include <filesystem>
#include <stdexcept>
#include <string>

#include "monoalt/runtime/text_file.hpp"

namespace monoalt::runtime {
namespace {

namespace fs = std::filesystem;

fs::path scratchDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return test::scratchDir("runtime_text_file/" + std::string(info->test_suite_name()) + "." + info->name());
}

// The message readTextFile throws for `path`, or "" (with a failure) if it throws nothing.
std::string readError(const std::string& path, const std::string& what) {
  try {
    (void)readTextFile(path, what);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  ADD_FAILURE() << "nothing thrown for " << path;
  return {};
}

TEST(TextFile, ReadsEveryByte) {
  // CRLF, a NUL, no final newline: nothing is translated or cut.
  const std::string text = std::string("a,b\r\n1,2\n\0x", 12) + "\n\nlast";
  const std::string path = test::writeFile((scratchDir() / "t.csv").string(), text);
  EXPECT_EQ(readTextFile(path, "table"), text);
}

TEST(TextFile, EmptyFileIsEmptyText) {
  const std::string path = test::writeFile((scratchDir() / "empty.yaml").string(), "");
  EXPECT_EQ(readTextFile(path, "config file"), "");
}

TEST(TextFile, MissingFileIsOneLineNamingPathAndWhat) {
  const std::string path = (scratchDir() / "nope.nmea").string();
  EXPECT_EQ(readError(path, "NMEA log"), path + ": cannot read NMEA log");
}

TEST(TextFile, DirectoryIsRefusedNotReadAsEmpty) {
  const std::string path = scratchDir().string();
  EXPECT_EQ(readError(path, "calibration table"), path + ": cannot read calibration table");
}

}  // namespace
}  // namespace monoalt::runtime
