down:
  width: 640
  height: 480
  focal_length_px: 812
gps:
  source: nmea_log
  port: 2947
