# Benchmarks print figures; they are run by hand (scripts/bench-tracking), never as timed tests.
add_executable(duet-bench-tracking tracking_bench.cpp)
target_link_libraries(duet-bench-tracking PRIVATE duet_tools tracker_io)
target_compile_definitions(duet-bench-tracking PRIVATE DUET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(duet-bench-align align_bench.cpp)
target_link_libraries(duet-bench-align PRIVATE duet_tools)
target_compile_definitions(duet-bench-align PRIVATE DUET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(duet-bench-motion motion_bench.cpp)
target_link_libraries(duet-bench-motion PRIVATE animator_motion)

add_executable(duet-bench-render render_bench.cpp)
target_link_libraries(duet-bench-render PRIVATE animator_render)

add_executable(duet-bench-generator generator_bench.cpp)
target_link_libraries(duet-bench-generator PRIVATE duet_tools animator_motion)
target_compile_definitions(duet-bench-generator PRIVATE DUET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(duet-bench-audio-model audio_model_bench.cpp)
target_link_libraries(duet-bench-audio-model PRIVATE duet_tools animator_audio_model)
target_compile_definitions(duet-bench-audio-model PRIVATE DUET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(duet-train-embedding train_embedding.cpp)
target_link_libraries(duet-train-embedding PRIVATE duet_tools)
target_compile_definitions(duet-train-embedding PRIVATE DUET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(duet-bench-midi midi_bench.cpp)
target_link_libraries(duet-bench-midi PRIVATE tracker_core common_app)
