find_package(Eigen3 3.3 REQUIRED NO_MODULE)
add_library(tracker_core STATIC
  core/src/features.cpp core/src/dtw.cpp core/src/odtw.cpp core/src/detector.cpp
  core/src/estimator.cpp core/src/tempo_model.cpp core/src/tracker.cpp core/src/violin_mask.cpp
  core/src/embedding.cpp core/src/transcriber.cpp core/src/alignment.cpp core/src/symbolic.cpp)
target_include_directories(tracker_core PUBLIC core/include)
target_link_libraries(tracker_core PUBLIC common common_fft PRIVATE Eigen3::Eigen)

add_library(tracker_io STATIC io/src/runner.cpp io/src/thread_pool.cpp io/src/session.cpp)
target_include_directories(tracker_io PUBLIC io/include)
target_link_libraries(tracker_io PUBLIC tracker_core protocol_udp audio_device duet_jack)

add_executable(duet-tracker app/main.cpp)
target_link_libraries(duet-tracker PRIVATE tracker_io common_app)
