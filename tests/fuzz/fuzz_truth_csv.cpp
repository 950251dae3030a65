// Fuzz target: the truth CSV of a simulated flight (runtime::parseTruthCsv, what readTruthCsv
// does with the file's text). Never fatal: it returns a table or nothing with a warning.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "monoalt/runtime/truth.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  std::string warning;
  const auto table = monoalt::runtime::parseTruthCsv(text, "truth.csv", warning);
  if (!table && warning.empty()) std::abort();  // unusable text is always explained
  if (table) {
    for (const auto& [frame, row] : table->rows) {
      for (const auto& column : table->columns) (void)table->get(frame, column);
    }
  }
  return 0;
}
