log:
  file: ""
record:
  codec: ffv1
capture:
  down:
    source: file
    video: "a b.mkv"
