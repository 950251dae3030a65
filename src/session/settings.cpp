// SessionSettings: the derived parameters that follow the camera keys.
#include "monoalt/session/settings.hpp"

namespace monoalt::session {

void SessionSettings::finalise() {
  for (CameraSettings* cam : {&down, &forward}) {
    if (!cam->principal_point_set) cam->principal_point_px = {(cam->width - 1) / 2.0, (cam->height - 1) / 2.0};
  }
  motion.field = {down.interlaced, down.field};
  motion.principal_point_px = down.principal_point_px;
  altitude.focal_length_px = down.focal_length_px;
  altitude.principal_point_px = down.principal_point_px;
}

}  // namespace monoalt::session
