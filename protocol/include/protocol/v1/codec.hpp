#pragma once
// Encode, decode and validate duet/1 packets.
//
// decode() never throws: it returns a DecodeResult with a Reject reason and a message naming the
// field, so receivers can count rejections by reason and carry on. Unknown fields are ignored;
// a different major version ("duet/2") is rejected as kBadVersion, a packet without a "duet/"
// version as kForeign.
#include <span>
#include <string>
#include <string_view>

#include "protocol/v1/messages.hpp"

namespace protocol::v1 {

enum class Reject : std::uint8_t {
  kNone = 0,
  kOversized,     // datagram larger than kMaxMessageSize
  kNotJson,       // not parseable as JSON
  kNotObject,     // JSON but not an object
  kForeign,       // no "v" field, or not a duet protocol
  kBadVersion,    // duet/N with N != 1
  kUnknownType,   // "type" other than "position"
  kMissingField,  // a required field is absent
  kBadType,       // a field has the wrong JSON type
  kOutOfRange,    // a value is NaN, infinite or outside its range
  kUnauthenticated,  // a key is configured and the packet's auth tag is missing or wrong
  kImplausible,   // well-formed, but contradicts the stream it claims to belong to (v1/gate.hpp);
                  // decode() never returns it, the receiver's Gate does
  kCount
};
inline constexpr std::size_t kRejectCount = static_cast<std::size_t>(Reject::kCount);
std::string_view toString(Reject r);  // "oversized", "not_json", ...

struct DecodeResult {
  Reject reject = Reject::kNone;
  std::string message;  // empty when accepted
  Position position;
  bool ok() const { return reject == Reject::kNone; }
};

// Throws std::length_error if the packet would exceed kMaxMessageSize (it cannot with valid fields).
std::string encode(const Position& p);
DecodeResult decode(std::string_view datagram);
// Checks ranges of an in-memory packet (used by encode and decode). Empty string = valid.
std::string validate(const Position& p);

// Cues (duet/1.2): the same envelope and rejections; "type" must be "cue".
struct CueResult {
  Reject reject = Reject::kNone;
  std::string message;
  Cue cue;
  bool ok() const { return reject == Reject::kNone; }
};
std::string encode(const Cue& c);
CueResult decodeCue(std::string_view datagram);
std::string validate(const Cue& c);

// Makes a random session id (16 lowercase hex characters).
std::array<char, kSessionIdLength + 1> makeSessionId();

}  // namespace protocol::v1
