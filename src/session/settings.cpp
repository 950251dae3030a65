// SessionSettings: the derived parameters that follow the camera keys.
#include "monoalt/session/settings.hpp"

namespace monoalt::session {

void SessionSettings::finalise() {
  for (CameraSettings* cam : {&down, &forward}) {
    if (!cam->principal_point_set) cam->principal_point_px = {(cam->width - 1) / 2.0, (cam->height - 1) / 2.0};
  }
  // A calibrated camera matrix knows the principal point better than the image centre does.
  const std::vector<double>& k = down_lens.camera_matrix;
  if (k.size() == 9 && !down.principal_point_set) down.principal_point_px = {k[2], k[5]};
  motion.field = {down.interlaced, down.field};
  motion.principal_point_px = down.principal_point_px;
  motion.lens = {down.focal_length_px, down.focal_length_px, down.principal_point_px.x, down.principal_point_px.y, {}};
  if (k.size() == 9) motion.lens = {k[0], k[4], k[2], k[5], {}};
  for (std::size_t i = 0; i < down_lens.dist_coeffs.size() && i < motion.lens.dist.size(); ++i) {
    motion.lens.dist[i] = down_lens.dist_coeffs[i];
  }
  altitude.focal_length_px = down.focal_length_px;
  altitude.principal_point_px = down.principal_point_px;
}

}  // namespace monoalt::session
