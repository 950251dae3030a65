// Whether this machine can show the operator window, decided before it is opened: Qt (behind
// OpenCV's highgui) aborts the whole process on a display it cannot use.
#pragma once

#include <string>

namespace monoalt::ui {

/// Why no operator window can be opened here, one line; empty when one can. In order: neither
/// DISPLAY nor WAYLAND_DISPLAY set; no X server or Wayland compositor accepting a connection
/// where they point; a window that cannot be opened (tried in a child process, so that an abort
/// ends the child, not the caller; bounded by `timeout_s`). With QT_QPA_PLATFORM set (e.g.
/// offscreen) only the child's try decides. Call it before starting threads (it forks).
std::string displayProblem(double timeout_s = 5.0);

}  // namespace monoalt::ui
