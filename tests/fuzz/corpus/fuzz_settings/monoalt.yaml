# monoalt example configuration: every key, with its unit, range and default.
# Precedence (SPEC section 8): built-in defaults < the bundle's flight.yaml < --config FILE
# < --set KEY=VALUE. Unknown keys are warned about; a wrong type or an out-of-range value is an
# error naming the file and the key. Every value below is the built-in default.

down:                          # downward camera and the altitude pipeline (SPEC section 3)
  width: 640                   # frame width, pixels, [16, 8192]
  height: 480                  # frame height, pixels, [16, 8192]
  interlaced: true             # use one field of each frame (NTSC); false for progressive cameras
  field: top                   # top (even rows, first in time) | bottom
  focal_length_px: 800.0       # f / W_pixel of the paper's eq. 3, full-frame pixels, (0, 1e5]
  # principal_point_px: [319.5, 239.5]   # frame pixels; default the image centre
  block_size: 32               # feature block side, grid pixels (field rows vertically), [8, 64]
  feature_rule: adaptive       # adaptive | paper. paper: edge point if |Gx|+|Gy| >= sobel_threshold.
                               # adaptive (default): the threshold is the feature_quantile of the
                               # frame's |Gx|+|Gy|, clamped to [min_sobel_threshold, sobel_threshold]
                               # (the paper's 160 leaves soft ground with no features at all)
  sobel_threshold: 160         # 8-bit grey, [1, 2040]; paper value, and the adaptive ceiling
  min_sobel_threshold: 40      # adaptive floor, [1, 2040]
  feature_quantile: 0.75       # adaptive quantile, [0, 1]
  min_edge_points: 30          # a feature block has more edge points than this, [0, 4096]
  search_x_px: 32              # horizontal search half-range, frame pixels, [1, 256]
  search_y_px: 32              # vertical search half-range, frame pixels (16 field rows), [2, 256]
  threads: 1                   # threads the blocks of a pair are split between, [1, 2]; same result
  subpixel: true               # sub-pixel refinement of every trusted match
  subpixel_fit: lucas_kanade   # lucas_kanade (default) | equiangular | parabola
  lk_presmooth_sigma: 1.5      # Gaussian smoothing before Lucas-Kanade, grid pixels, [0, 5]
  attitude_compensation: skyline  # skyline (default): remove the aircraft's rotation between the two
                               #   fields (roll, pitch from the forward skyline; yaw from the vectors) | off
  estimate_yaw: true           # with compensation, yaw from the curl of the vectors (the horizon cannot see it)
  attitude_window_s: 0.1       # skyline fixes within this of a field are smoothed, s, [0.02, 1]; the
                               #   altitude waits this long for the later fixes
  attitude_wait: frame         # frame (default): a frame waits for the forward field covering its second
                               #   field (~33 ms) | window: for the fixes attitude_window_s after it
  rotation_source: fused       # fused (default): the rotation between fields from the skyline and the
                               #   forward visual gyro, weighted by their errors, either where the other
                               #   fails | gyro: the gyro first | skyline: the skyline first
  without_skyline: level       # level (default): a pair the skyline gives no attitude for is measured as
                               #   level, yaw removed, flagged attitude 0 | withhold: no altitude (see below)
  max_rate_without_skyline_deg_s: 1.0  # withhold only: a pair without skyline attitude has no altitude while
                               #   the skyline worked within 1 s or the last rotation was faster than this
  control_height: vertical     # vertical (default: depth x cos tilt) | depth (along the optical axis): for the pitch law
  trust_rule: adaptive         # adaptive (default) | paper (SAD_min > 1024*epsilon, SAD_2 gap < 1024*alpha)
  epsilon: 5                   # paper rule (a), grey levels per pixel, [0, 255]
  alpha: 2                     # paper rule (b), grey levels per pixel, [0, 255]
  trust_floor_ratio: 1.0       # adaptive (a): SAD floor / SAD slope, pixels, (0, 100]
  trust_noise_ratio: 2.5       # adaptive (a): floor / the frame's lower-quartile floor, (0, 100]
  trust_second_ratio: 0.5      # adaptive (b): (SAD_2 - SAD_min) / gentler slope, [0, 100]
  second_sad: as_needed        # as_needed (default) | exact: the matcher finds SAD_2 only as far as rule (b)
                               #   needs it (same statuses and outputs, faster), or always as the reference
  direction_tolerance_deg: 2   # direction vectors lie within this of theta_max, degrees, (0, 45]
  disparity_model: quadratic   # quadratic (robust fit of d = a + bx + cy + dx^2 + exy + fy^2, at the
                               # image centre) | plane (d = a + bx + cy: exact on flat ground only) | paper
  disparity_quantile: 0.2      # paper model: quantile of the along-track magnitudes, [0, 1]
  filter: kalman               # none | median5 | kalman (altitude and climb rate); raw always logged
  calibration_table: ""        # CSV baseline_m,detected_m,actual_m (SPEC section 6); "" = none
                               # e.g. data/calibration/example_calibration.csv

forward:                       # forward camera (skyline -> roll law, attitude compensation); same camera keys as down
  width: 640
  height: 480
  interlaced: true
  field: top
  focal_length_px: 500.0
  # principal_point_px: [319.5, 239.5]
  confirm_frames: 3            # skyline detections in a row before one counts, [1, 30]: a road edge on a view
                               #   of the ground moves with the ground, a horizon does not
  max_roll_step_deg: 5.0       # largest roll change between consecutive confirmed detections, (0, 90]
  max_offset_step_px: 6.0      # largest horizon offset change between consecutive frames, px, (0, 500]
  mount_pitch_deg: 0.0         # nose-up angle of the camera on the airframe, [-45, 45]: the level horizon is
                               #   f tan(this) below the image centre; calibrate on the ground
  gyro: true                   # the visual gyro (rotation between forward fields, any textured view)
  level_time_s: 60.0           # the skyline's pitch averaged over this long is the level position, s,
                               #   [0, 3600]: a tree line or ridge off the centre is not pitch; 0: mount only

gps:
  speed_source: fused          # fused (Kalman filter, default) | geodesic (the paper) | receiver
  window_s: 0.5                # geodesic sliding window, s, (0, 10]
  accel_noise_mps2: 0.01       # fused: white-acceleration process noise, (0, 100]
  position_sigma_m: 2.0        # fused: starting position sigma (then learnt from the fixes), m
  speed_sigma_mps: 0.05        # fused: receiver speed-over-ground sigma, m/s
  max_age_s: 1.0               # an older GPS speed is stale: no altitude, s, (0, 60]
  min_speed_mps: 3.0           # no altitude below this ground speed, m/s, [0, 100]
  source: gpsd                 # gpsd | nmea_log (live daemon): a running gpsd, or the NMEA log below, each
                               #   epoch handed out when its time comes on the session clock (the recorded
                               #   time with --from-bundle; with capture cards the log is in the past)
  host: localhost              # gpsd (live daemon)
  port: 2947                   # [1, 65535]
  # nmea_log: FLIGHT/gps.nmea  # source: nmea_log (--from-bundle sets the bundle's gps.nmea)

control:
  target_altitude_m: 30.0      # height above ground to hold, m, [1, 1000]
  roll_gain_v_per_deg: 0.05    # roll P law, V per degree, [0, 1]
  pitch_invert: false          # servo polarity (mirror about 2.5 V)
  roll_invert: false
  # --- live daemon (monoalt run, SPEC section 7; replay accepts and ignores these) ---
  socket: "$XDG_RUNTIME_DIR/monoalt.sock"   # Unix socket of `monoalt ctl` (/tmp/monoalt-UID.sock without XDG_RUNTIME_DIR)
  mode_input_channel: -1       # comedi digital input line: rising edge AUTO, falling MANUAL; -1 = none

capture:                       # one V4L2 capture card per camera, or a recorded video played in real time
  down:
    source: v4l2               # v4l2 | file | none
    device: /dev/video0        # see docs/99-monoalt-capture.rules for stable names
    input: 0                   # VIDIOC_S_INPUT: 0 composite on most cards, [0, 255]
    pixel_format: YUYV         # YUYV | GREY (640x480 from down.width/height)
    # video: FLIGHT/down.mkv   # source: file (what --from-bundle sets)
    # frames_csv: FLIGHT/down.csv
  forward:
    source: v4l2
    device: /dev/video1
    input: 0
    pixel_format: YUYV
    # video: FLIGHT/forward.mkv
    # frames_csv: FLIGHT/forward.csv

dac:
  kind: comedi                 # comedi | csv (every sample to csv_path: utc,mode,pitch_v,roll_v)
  device: /dev/comedi0         # the first analog-output subdevice is used, 0-5 V range
  pitch_channel: 0             # [0, 255]
  roll_channel: 1
  # csv_path: dac.csv

log:
  file: ""                     # rotating log file (10 MB x 5); "" = console only

record:                        # what `monoalt run --record DIR` writes (a flight bundle, SPEC section 7)
  codec: ffvhuff               # ffvhuff | ffv1, both lossless (replay sees the daemon's very pixels).
                               # ffvhuff keeps the daemon under 100 MB; ffv1 files are about 0.7x the
                               # size but FFmpeg 5.1's FFV1 encoder holds ~48 MB per camera
                               # (docs/performance_history.md, "Memory while recording")
  # --- end live daemon ---

failsafe:
  altitude_timeout_s: 0.5      # pitch neutral without a valid altitude for this long, s
  skyline_timeout_s: 0.5       # roll neutral without a valid skyline for this long, s
