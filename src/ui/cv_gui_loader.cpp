// Finds and loads libmonoalt_cvgui.so (see cv_gui.hpp) once per process.
#include <dlfcn.h>

#include <filesystem>
#include <mutex>
#include <stdexcept>

#include "monoalt/ui/cv_gui.hpp"

namespace monoalt::ui {

CvGui& cvGui(const std::string& needed_for) {
  static std::mutex mutex;
  static CvGui* gui = nullptr;
  std::lock_guard lock(mutex);
  if (gui != nullptr) return *gui;
  // Beside the binary first (the build tree and an installed bin/ alike), then LD_LIBRARY_PATH etc.
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  std::string tried;
  void* handle = nullptr;
  if (!ec) {
    const std::string beside = (exe.parent_path() / kCvGuiModule).string();
    handle = dlopen(beside.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (handle == nullptr) tried = dlerror();
  }
  if (handle == nullptr) {
    handle = dlopen(kCvGuiModule, RTLD_NOW | RTLD_LOCAL);
    if (handle == nullptr) {
      const char* err = dlerror();
      if (tried.empty()) tried = err != nullptr ? err : "not found";
      throw std::runtime_error(std::string(kCvGuiModule) + " (OpenCV's imgcodecs and highgui) is needed for " +
                               needed_for + " but cannot be loaded: " + tried);
    }
  }
  using Entry = CvGui* (*)();
  auto entry = reinterpret_cast<Entry>(dlsym(handle, kCvGuiEntry));
  if (entry == nullptr) {
    throw std::runtime_error(std::string(kCvGuiModule) + ": has no " + kCvGuiEntry +
                             " (a module of another monoalt version?), needed for " + needed_for);
  }
  gui = entry();
  return *gui;
}

}  // namespace monoalt::ui
