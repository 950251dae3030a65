# The visual gyro on real landscape photographs viewed at two known attitudes, near ground with
# parallax, and frames it must refuse.
monoalt_test(test_visual_gyro SOURCES test_visual_gyro.cpp LIBS monoalt::vision monoalt::sim hwy::hwy opencv_imgcodecs
  LABELS unit)
