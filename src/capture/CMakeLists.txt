monoalt_module(capture SOURCES file_source.cpp prefetch_source.cpp v4l2_source.cpp realtime_source.cpp
  open_frame_source.cpp media_writer.cpp ffmpeg_decoder.cpp field_order.cpp frame_timing.cpp recording_reader.cpp
  PUBLIC_DEPS monoalt::core Threads::Threads PRIVATE_DEPS opencv_imgproc PkgConfig::LIBAV spdlog::spdlog)
