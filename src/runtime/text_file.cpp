// Whole-file reads with one error message for every loader.
#include "monoalt/runtime/text_file.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace monoalt::runtime {

std::string readTextFile(const std::string& path, const std::string& what) {
  // A directory opens on Linux and reads as empty: an empty config or log, not an error, unless
  // it is refused here.
  std::error_code ec;
  std::ifstream in;
  if (!std::filesystem::is_directory(path, ec)) in.open(path, std::ios::binary);
  if (!in.is_open()) throw std::runtime_error(path + ": cannot read " + what);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace monoalt::runtime
