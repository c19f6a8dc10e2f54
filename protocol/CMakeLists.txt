find_package(OpenSSL REQUIRED)
add_library(protocol STATIC src/codec.cpp src/gate.cpp src/osc.cpp src/auth.cpp)
target_include_directories(protocol PUBLIC include)
target_link_libraries(protocol PUBLIC common PRIVATE OpenSSL::Crypto)

add_library(protocol_udp STATIC udp/src/udp.cpp udp/src/cue.cpp)
target_include_directories(protocol_udp PUBLIC udp/include)
target_link_libraries(protocol_udp PUBLIC protocol Boost::headers Threads::Threads)
