# Skyline detection on real landscape photographs rotated by known angles and on synthetic scenes.
monoalt_test(test_skyline SOURCES test_skyline.cpp LIBS monoalt::vision opencv_imgcodecs LABELS unit)
# The forward test corpus of issue 13 (photos rolled, shifted, blurred, noised; known-line
# composites; no-horizon views) through the raw detector and the gated ForwardPipeline; one
# process, as its four tests share the rendered corpus.
monoalt_test(test_skyline_corpus SOURCES test_skyline_corpus.cpp LIBS monoalt_forward_corpus LABELS unit TIMEOUT 600
  ONE_PROCESS)
