#pragma once
// What the fuzz targets share: a check that aborts (so libFuzzer reports it with its input),
// and the rule that a parser may refuse input only with duet::Error (a named, counted reason);
// any other exception escapes the target and is reported as a crash.
#include <cstdlib>

#define FUZZ_CHECK(cond)        \
  do {                          \
    if (!(cond)) std::abort();  \
  } while (0)
