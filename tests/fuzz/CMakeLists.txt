# Fuzz targets for every parser of outside input. Two builds of the same sources:
# - the normal build (g++) links each target with replay_main.cpp into fuzz_replay_<name>, and
#   CTest replays the seed corpus (corpus/<name>/) through it: the regression test;
# - a clang build with -DDUET_FUZZ=ON (scripts/fuzz) links them with libFuzzer, ASan and UBSan
#   into fuzz_<name> for coverage-guided fuzzing.
set(DUET_FUZZ_TARGETS packet midi audio manifest config stream control)
set(fuzz_libs_packet protocol)
set(fuzz_libs_midi common)
set(fuzz_libs_audio common)
set(fuzz_libs_manifest common)
set(fuzz_libs_config tracker_core animator_config)
set(fuzz_libs_stream animator_io protocol)
set(fuzz_libs_control animator_console protocol)

if(DUET_FUZZ)
  add_custom_target(fuzzers)
endif()
foreach(t ${DUET_FUZZ_TARGETS})
  if(DUET_FUZZ)
    add_executable(fuzz_${t} fuzz_${t}.cpp)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    add_dependencies(fuzzers fuzz_${t})
    set(exe fuzz_${t})
  else()
    add_executable(fuzz_replay_${t} fuzz_${t}.cpp replay_main.cpp)
    set(exe fuzz_replay_${t})
    add_test(NAME fuzz.replay.${t} COMMAND ${exe} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t})
    set_tests_properties(fuzz.replay.${t} PROPERTIES TIMEOUT 120)
  endif()
  target_include_directories(${exe} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${exe} PRIVATE ${fuzz_libs_${t}})
endforeach()
