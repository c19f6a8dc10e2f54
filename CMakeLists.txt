cmake_minimum_required(VERSION 3.22)
project(duet VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(DUET_BUILD_TESTS "Build the GoogleTest suite" ON)
option(DUET_FUZZ "Build the libFuzzer targets (clang; see scripts/fuzz)" OFF)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

if(DUET_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "DUET_FUZZ needs clang (CXX=clang++): libFuzzer is part of clang")
  endif()
  # Everything the targets link is instrumented for coverage, ASan and UBSan.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

add_compile_options(-Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wno-missing-field-initializers)

find_package(PkgConfig REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(Threads REQUIRED)
find_package(Boost 1.74 REQUIRED)           # Asio is header-only
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(SAMPLERATE REQUIRED IMPORTED_TARGET samplerate)
pkg_check_modules(FFTW REQUIRED IMPORTED_TARGET fftw3f)
pkg_check_modules(FLUIDSYNTH REQUIRED IMPORTED_TARGET fluidsynth)
pkg_check_modules(PORTAUDIO REQUIRED IMPORTED_TARGET portaudio-2.0)
pkg_check_modules(JACK REQUIRED IMPORTED_TARGET jack)

# One version string for every binary; the protocol version comes from protocol/.
configure_file(common/include/common/version.hpp.in
               ${CMAKE_BINARY_DIR}/generated/common/version.hpp @ONLY)

# Dependencies point one way: common <- protocol <- cores <- io/synth <- apps.
add_subdirectory(common)
add_subdirectory(protocol)
add_subdirectory(tracker)
add_subdirectory(animator)
add_subdirectory(tools)
add_subdirectory(bench)

# `cmake --install build --prefix /usr/local`: the three programs, and the data they look for in
# <prefix>/share/duet (common/data_dir.hpp).
install(TARGETS duet duet-tracker duet-animator RUNTIME DESTINATION bin)
install(DIRECTORY models configs pieces DESTINATION share/duet)

if(DUET_FUZZ)
  add_subdirectory(tests/fuzz)
elseif(DUET_BUILD_TESTS)
  # No GoogleTest is an error, not a suite of zero tests that passes (-DDUET_BUILD_TESTS=OFF to
  # build without tests).
  find_package(GTest)
  if(NOT GTest_FOUND)
    message(FATAL_ERROR "GoogleTest not found: apt-get install libgtest-dev (scripts/test does), or configure with -DDUET_BUILD_TESTS=OFF")
  endif()
  enable_testing()
  add_subdirectory(tests)
endif()
