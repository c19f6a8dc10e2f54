add_library(common STATIC
  src/audio_file.cpp src/bundle.cpp src/cli.cpp src/config.cpp src/csv.cpp src/data_dir.cpp src/log.cpp src/midi.cpp
  src/dot.cpp src/monotone_map.cpp src/resampler.cpp src/status_line.cpp src/tempo_curve.cpp)
target_include_directories(common PUBLIC include ${CMAKE_BINARY_DIR}/generated)
# The source tree: where a binary run from build/bin finds models/ and configs/ (common/data_dir.hpp).
set_source_files_properties(src/data_dir.cpp PROPERTIES COMPILE_DEFINITIONS DUET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(common PUBLIC nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE PkgConfig::SNDFILE PkgConfig::SAMPLERATE)

# PortAudio devices: a separate library, so cores never link PortAudio.
add_library(audio_device STATIC device/src/device.cpp)
target_include_directories(audio_device PUBLIC device/include)
target_link_libraries(audio_device PUBLIC common PRIVATE PkgConfig::PORTAUDIO PkgConfig::SAMPLERATE)

# The one real FFT (FFTW, its planner under one lock): common/fft.hpp.
add_library(common_fft STATIC src/fft.cpp)
target_link_libraries(common_fft PUBLIC common PRIVATE PkgConfig::FFTW)

# What the programs share around their wiring: the command line (CLI11, header-only, Debian's
# libcli11-dev), the main() error wrapper, the status line.
find_package(CLI11 2.1 REQUIRED CONFIG)
add_library(common_app STATIC src/app.cpp)
target_link_libraries(common_app PUBLIC common CLI11::CLI11)

# MIDI through a native JACK client (common/jack/midi.hpp): MIDI in for the tracker, MIDI out
# for the animator and `duet play --midi`.
add_library(duet_jack STATIC jack/src/client.cpp jack/src/midi.cpp jack/src/audio.cpp)
target_include_directories(duet_jack PUBLIC jack/include)
target_link_libraries(duet_jack PUBLIC common audio_device PRIVATE PkgConfig::JACK)
