add_library(animator_core STATIC core/src/follower.cpp core/src/score_player.cpp)
target_include_directories(animator_core PUBLIC core/include)
target_link_libraries(animator_core PUBLIC common protocol)

add_library(animator_synth STATIC synth/src/synth.cpp synth/src/performer.cpp synth/src/engine.cpp)
target_include_directories(animator_synth PUBLIC synth/include)
target_link_libraries(animator_synth PUBLIC animator_core audio_device PRIVATE PkgConfig::FLUIDSYNTH)

add_executable(duet-animator app/main.cpp)
target_link_libraries(duet-animator PRIVATE animator_synth protocol_udp audio_device)
