# Embeds the console page in the binary: cmake -DIN=page.html -DOUT=page.cpp -P embed.cmake
file(READ "${IN}" CONTENT)
string(FIND "${CONTENT}" ")DUETPAGE\"" CLASH)
if(NOT CLASH EQUAL -1)
  message(FATAL_ERROR "${IN} contains the raw string's delimiter")
endif()
file(WRITE "${OUT}" "// Generated from animator/console/web/console.html by embed.cmake: do not edit.\n#include \"animator/console/server.hpp\"\n\nnamespace animator::console {\nconst char* const kConsolePage = R\"DUETPAGE(${CONTENT})DUETPAGE\";\n}  // namespace animator::console\n")
