# Cameras of this simulated session (a config fragment; SPEC section 8).
down:
  width: 640
  height: 480
  interlaced: true
  field: top
  focal_length_px: 800.000000
  principal_point_px: [319.500, 239.500]
forward:
  width: 640
  height: 480
  interlaced: true
  field: top
  focal_length_px: 500.000000
  principal_point_px: [319.500, 239.500]
