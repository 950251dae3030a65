# Field configuration of the ground station: `monoalt run --config config/field.yaml`.
# The keys to check for this station. Their values are the built-in defaults except the capture
# devices (the udev names of docs/99-monoalt-capture.rules) and the log file; config/monoalt.yaml
# documents every key. (tests/unit/runtime/test_config_files.cpp holds the file to this.)
# Check before each flight: docs/operator_guide.md, "Pre-flight checks".

down:                          # downward camera (altitude)
  width: 640
  height: 480
  interlaced: true
  field: top
  focal_length_px: 800.0       # from the lens calibration of this camera (SPEC section 6)
  # calibration_table: /etc/monoalt/calibration.csv

forward:                       # forward camera (skyline -> roll)
  width: 640
  height: 480
  interlaced: true
  field: top
  focal_length_px: 500.0

capture:
  down:    {source: v4l2, device: /dev/monoalt-down, input: 0, pixel_format: YUYV}
  forward: {source: v4l2, device: /dev/monoalt-forward, input: 0, pixel_format: YUYV}

gps:
  host: localhost
  port: 2947
  max_age_s: 1.0               # older GPS speed (or gpsd silent this long): no altitude

dac:
  kind: comedi
  device: /dev/comedi0
  pitch_channel: 0
  roll_channel: 1

control:
  target_altitude_m: 30.0
  roll_gain_v_per_deg: 0.05
  pitch_invert: false          # set on the bench so that nose-up stick raises pitch_v (guide)
  roll_invert: false
  socket: "$XDG_RUNTIME_DIR/monoalt.sock"
  mode_input_channel: -1       # e.g. 0: AUTO switch wired to digital input 0 of the comedi card

failsafe:
  altitude_timeout_s: 0.5
  skyline_timeout_s: 0.5

log:
  file: /var/log/monoalt/monoalt.log
