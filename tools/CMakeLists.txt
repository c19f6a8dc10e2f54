# OpenCV's DNN module (and imgproc) for `duet pose`, from Debian's component packages.
find_library(OPENCV_DNN_LIB opencv_dnn REQUIRED)
find_library(OPENCV_IMGPROC_LIB opencv_imgproc REQUIRED)
add_library(opencv_dnn INTERFACE)
target_link_libraries(opencv_dnn INTERFACE ${OPENCV_DNN_LIB} ${OPENCV_IMGPROC_LIB} opencv_video)

add_library(duet_tools STATIC duet/render.cpp duet/room.cpp duet/roles.cpp duet/prepare.cpp duet/eval.cpp duet/relay.cpp duet/eval_tracking.cpp duet/eval_motion.cpp duet/motion_data.cpp duet/pose_video.cpp duet/sampled_piano.cpp)
target_include_directories(duet_tools PUBLIC .)
target_link_libraries(duet_tools PUBLIC tracker_core animator_synth animator_motion animator_audio_model protocol_udp common_fft
  PRIVATE opencv_dnn)

add_executable(duet duet/main.cpp duet/commands.cpp duet/cmd_piece.cpp duet/cmd_motion.cpp duet/cmd_eval.cpp duet/cmd_live.cpp)
target_link_libraries(duet PRIVATE duet_tools audio_device duet_jack animator_render common_app)

pkg_check_modules(LIBPNG REQUIRED IMPORTED_TARGET libpng)
add_library(plot STATIC plot/plot.cpp)
target_include_directories(plot PUBLIC .)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo cairo-svg)
target_link_libraries(plot PRIVATE PkgConfig::LIBPNG PkgConfig::CAIRO)
target_link_libraries(duet_tools PUBLIC plot)
