include(GoogleTest)

add_library(test_support STATIC support/midi_builder.cpp support/alloc_counter.cpp)
target_include_directories(test_support PUBLIC support)



# One test binary per library (tests/unit/<library>/), linking only that library and what it
# depends on, so the build itself enforces the boundaries.
function(duet_library_tests name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(duet_${name}_tests ${T_SOURCES})
  target_link_libraries(duet_${name}_tests PRIVATE test_support ${T_LIBS} GTest::gtest_main)
  target_compile_definitions(duet_${name}_tests PRIVATE
    DUET_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data" DUET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(duet_${name}_tests DISCOVERY_TIMEOUT 60)
endfunction()
duet_library_tests(common SOURCES unit/common/test_common.cpp unit/common/test_midi.cpp unit/common/test_resampler.cpp
  LIBS common)
duet_library_tests(protocol SOURCES unit/protocol/test_protocol.cpp unit/protocol/test_gate.cpp LIBS protocol_udp)
duet_library_tests(tracker_core SOURCES unit/tracker_core/test_embedding.cpp unit/tracker_core/test_violin_mask.cpp
  unit/tracker_core/test_symbolic.cpp
  LIBS tracker_core)
duet_library_tests(tracker_io SOURCES unit/tracker_io/test_anytime.cpp unit/tracker_io/test_features_dtw.cpp LIBS tracker_io)
duet_library_tests(animator_core SOURCES unit/animator_core/test_animator.cpp LIBS animator_core)
duet_library_tests(animator_motion SOURCES unit/animator_motion/test_body.cpp unit/animator_motion/test_hands.cpp LIBS animator_motion)
duet_library_tests(animator_avatar SOURCES unit/animator_avatar/test_avatar.cpp LIBS animator_avatar)
duet_library_tests(animator_stage SOURCES unit/animator_stage/test_stage.cpp LIBS animator_stage)
duet_library_tests(animator_vmc SOURCES unit/animator_vmc/test_vmc.cpp LIBS animator_vmc)
duet_library_tests(animator_console SOURCES unit/animator_console/test_console.cpp LIBS animator_console PkgConfig::LIBLO)
duet_library_tests(animator_io SOURCES unit/animator_io/test_session.cpp unit/animator_io/test_recorder.cpp LIBS animator_io)
# The offline tools (tools/duet: render, prepare, eval, relay, motion data, poses) and what they
# exercise end to end.
duet_library_tests(tools SOURCES unit/tools/test_alignment.cpp unit/tools/test_audio_model.cpp unit/tools/test_eval_motion.cpp
  unit/tools/test_generator.cpp unit/tools/test_motion.cpp unit/tools/test_pose_video.cpp unit/tools/test_roles.cpp
  unit/tools/test_sampled_piano.cpp unit/tools/test_sound.cpp unit/tools/test_tracking.cpp unit/tools/test_transcriber.cpp
  unit/tools/test_faults.cpp
  LIBS duet_tools tracker_io animator_synth opencv_dnn)
duet_library_tests(plot SOURCES unit/plot/test_plot.cpp LIBS plot)
duet_library_tests(configs SOURCES unit/configs/test_config_docs.cpp LIBS tracker_core animator_config animator_motion)

# Realtime safety: the audio callbacks' bodies under a process-wide allocator and mutex
# interposer (its own executable, so nothing else runs under it).
add_executable(duet_rt_tests rt/test_rt.cpp rt/interpose.cpp)
target_link_libraries(duet_rt_tests PRIVATE animator_synth audio_device GTest::gtest_main ${CMAKE_DL_LIBS})
target_include_directories(duet_rt_tests PRIVATE support)
gtest_discover_tests(duet_rt_tests DISCOVERY_TIMEOUT 60)

# The renderer needs an X display: run under Xvfb with Mesa's software OpenGL.
add_executable(duet_render_tests render/test_render.cpp)
target_link_libraries(duet_render_tests PRIVATE animator_render plot GTest::gtest_main)
target_include_directories(duet_render_tests PRIVATE support)
target_compile_definitions(duet_render_tests PRIVATE DUET_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
  DUET_TEST_ARTEFACTS="${PROJECT_BINARY_DIR}/test-artefacts")
add_test(NAME render.xvfb COMMAND xvfb-run -a -s "-screen 0 640x480x24 -noreset" $<TARGET_FILE:duet_render_tests>)
set_tests_properties(render.xvfb PROPERTIES TIMEOUT 120)

# Process-level tests: the real binaries, as a user runs them.
foreach(t cli_errors loopback device midi jack video listeners flood netns motion hostile session gltf console)
  add_test(NAME integration.${t}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/integration/${t}.sh ${CMAKE_BINARY_DIR}/bin ${PROJECT_SOURCE_DIR})
  set_tests_properties(integration.${t} PROPERTIES TIMEOUT 300)
endforeach()

# Every parser of outside input replays its fuzzing seed corpus (the fuzzers: scripts/fuzz).
add_subdirectory(fuzz)

# Hostile traffic for the flood test (tests/integration/flood.sh), and forged packets that are
# well-formed and in range for the hostile-relay test (tests/integration/hostile.sh).
add_executable(duet_flood support/flood.cpp)
target_link_libraries(duet_flood PRIVATE Boost::headers Threads::Threads)
add_executable(duet_hostile support/hostile.cpp)
target_link_libraries(duet_hostile PRIVATE duet_tools protocol_udp)
# The flood measures the audio thread and the window under load: alone, not beside other tests.
set_tests_properties(integration.flood integration.hostile PROPERTIES RUN_SERIAL TRUE)
# The JACK dummy driver is not realtime: starved of the CPU by tests beside it, it skips cycles
# and its frame clock leaves the wall clock, which the MIDI timing checks compare with.
set_tests_properties(integration.midi integration.jack PROPERTIES RUN_SERIAL TRUE)
set_tests_properties(integration.netns PROPERTIES SKIP_RETURN_CODE 77)
