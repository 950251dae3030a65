// Fuzz target: a settings YAML file through the loader (SettingsLoader::addYaml, then load).
// The documented error is ConfigError, one line naming the source; anything else escaping fails.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "monoalt/runtime/settings.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  monoalt::runtime::SettingsLoader loader;
  try {
    loader.addYaml(text, "fuzz.yaml");
    (void)loader.load();
  } catch (const monoalt::runtime::ConfigError& e) {
    if (std::string(e.what()).find('\n') != std::string::npos && text.find('\n') == std::string::npos) {
      std::abort();  // a multi-line message that the input did not bring
    }
  }
  return 0;
}
