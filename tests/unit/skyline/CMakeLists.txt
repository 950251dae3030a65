# Skyline detection on real landscape photographs rotated by known angles and on synthetic scenes.
monoalt_test(test_skyline SOURCES test_skyline.cpp LIBS monoalt::vision opencv_imgcodecs LABELS unit)
