add_library(animator_core STATIC core/src/follower.cpp core/src/score_player.cpp)
target_include_directories(animator_core PUBLIC core/include)
target_link_libraries(animator_core PUBLIC common protocol)

add_library(animator_synth STATIC synth/src/synth.cpp synth/src/performer.cpp synth/src/engine.cpp synth/src/midi_out.cpp)
target_include_directories(animator_synth PUBLIC synth/include)
target_link_libraries(animator_synth PUBLIC animator_core audio_device PRIVATE PkgConfig::FLUIDSYNTH)

# OpenCV's video I/O, from Debian's component packages (they ship no CMake config or .pc file).
find_path(OPENCV_INCLUDE_DIR opencv2/videoio.hpp PATH_SUFFIXES opencv4 REQUIRED)
find_library(OPENCV_CORE_LIB opencv_core REQUIRED)
find_library(OPENCV_VIDEOIO_LIB opencv_videoio REQUIRED)
add_library(opencv_video INTERFACE)
target_include_directories(opencv_video SYSTEM INTERFACE ${OPENCV_INCLUDE_DIR})
target_link_libraries(opencv_video INTERFACE ${OPENCV_VIDEOIO_LIB} ${OPENCV_CORE_LIB})

# Motion: pose sequences, the score-driven generator, the IK binding onto an avatar's skeleton,
# the instruments' binding and the Body that chains them (Eigen, pure).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
add_library(animator_motion STATIC motion/src/pose.cpp motion/src/ik.cpp motion/src/generator.cpp
  motion/src/motion_source.cpp motion/src/binding.cpp motion/src/body.cpp motion/src/fingering.cpp motion/src/hands.cpp)
target_include_directories(animator_motion PUBLIC motion/include)
target_link_libraries(animator_motion PUBLIC common Eigen3::Eigen)

# The paper's audio-to-body model (log-mel features through FFTW, LSTM inference in Eigen).
add_library(animator_audio_model STATIC motion/src/audio_model.cpp)
target_link_libraries(animator_audio_model PUBLIC animator_motion PRIVATE common_fft)

# The avatar: the project's own generated humanoid, glTF 2.0 / VRM reading and writing.
find_package(TinyGLTF REQUIRED)
add_library(animator_avatar STATIC avatar/src/generate.cpp avatar/src/gltf.cpp)
target_include_directories(animator_avatar PUBLIC avatar/include)
target_link_libraries(animator_avatar PUBLIC animator_motion PRIVATE TinyGLTF::TinyGLTF)

# The renderer: OpenGL 3.3 core through GLFW (Mesa's libGL exports the core entry points).
find_package(OpenGL REQUIRED)
pkg_check_modules(GLFW REQUIRED IMPORTED_TARGET glfw3)
# The stage's props, the quality setting and the camera director: pure, no OpenGL.
add_library(animator_stage STATIC render/src/stage.cpp render/src/camera.cpp)
target_include_directories(animator_stage PUBLIC render/include)
target_link_libraries(animator_stage PUBLIC animator_avatar animator_motion)
add_library(animator_render STATIC render/src/renderer.cpp)
target_include_directories(animator_render PUBLIC render/include)
target_link_libraries(animator_render PUBLIC animator_avatar animator_stage PRIVATE PkgConfig::GLFW OpenGL::GL)

# VMC protocol output (OSC bones for VTuber software).
add_library(animator_vmc STATIC vmc/src/vmc.cpp)
target_include_directories(animator_vmc PUBLIC vmc/include)
target_link_libraries(animator_vmc PUBLIC animator_motion protocol Boost::headers)

# The operator's console: HTTP, WebSocket (Boost.Beast) and OSC (liblo) control, the page embedded.
pkg_check_modules(LIBLO REQUIRED IMPORTED_TARGET GLOBAL liblo)
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/console_page.cpp
  COMMAND ${CMAKE_COMMAND} -DIN=${CMAKE_CURRENT_SOURCE_DIR}/console/web/console.html
          -DOUT=${CMAKE_CURRENT_BINARY_DIR}/console_page.cpp -P ${CMAKE_CURRENT_SOURCE_DIR}/console/embed.cmake
  DEPENDS console/web/console.html console/embed.cmake VERBATIM)
add_library(animator_console STATIC console/src/command.cpp console/src/server.cpp console/src/osc_control.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/console_page.cpp)
target_include_directories(animator_console PUBLIC console/include)
target_link_libraries(animator_console PUBLIC animator_synth Boost::headers Threads::Threads PRIVATE PkgConfig::LIBLO)

# The animator's config (its own library, so the config fuzzer reads it as the program does).
add_library(animator_config STATIC io/src/config.cpp)
target_include_directories(animator_config PUBLIC io/include)
target_link_libraries(animator_config PUBLIC animator_synth animator_console animator_stage)

# The live show and the offline concert as a library (the twin of tracker/io): the Session owns
# the receiver, the audio engine and its device or paced thread, the recorder, the window and VMC;
# the recorder writes the outputs off the audio thread.
add_library(animator_io STATIC io/src/recorder.cpp io/src/session.cpp io/src/session_file.cpp io/src/concert.cpp io/src/midi_output.cpp)
target_include_directories(animator_io PUBLIC io/include)
target_link_libraries(animator_io PUBLIC animator_config animator_synth animator_render animator_vmc protocol_udp
  audio_device animator_console duet_jack PRIVATE opencv_video)

add_executable(duet-animator app/main.cpp)
target_link_libraries(duet-animator PRIVATE animator_io common_app)
