monoalt_test(test_capture SOURCES test_capture.cpp LIBS monoalt::capture LABELS unit)
monoalt_test(test_video_file_source SOURCES test_video_file_source.cpp LIBS monoalt::capture opencv_videoio
  opencv_imgproc LABELS unit)
monoalt_test(test_media_writer SOURCES test_media_writer.cpp LIBS monoalt::capture opencv_videoio opencv_imgcodecs
  opencv_imgproc LABELS unit)
monoalt_test(test_import_timing SOURCES test_import_timing.cpp LIBS monoalt::capture opencv_imgproc LABELS unit)
