// Fuzz target: the Standard MIDI File reader. Properties: bad files are refused with
// duet::Error only; a file that reads writes back and reads again with the same notes; an
// excerpt of it never fails.
#include <cstddef>
#include <cstdint>
#include <span>

#include "common/error.hpp"
#include "common/midi.hpp"
#include "fuzz_check.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  duet::midi::File file;
  try {
    file = duet::midi::parse(std::span<const std::uint8_t>(data, size), "fuzz.mid");
  } catch (const duet::Error&) {
    return 0;
  }
  std::size_t notes = 0;
  for (const auto& t : file.tracks) notes += t.notes.size();
  const auto bytes = duet::midi::serialize(file);
  const duet::midi::File back = duet::midi::parse(bytes, "round-trip.mid");
  std::size_t notesBack = 0;
  for (const auto& t : back.tracks) notesBack += t.notes.size();
  FUZZ_CHECK(notes == notesBack);
  (void)duet::midi::excerpt(file, 0.0, 4.0);
  return 0;
}
