#pragma once
// Optional packet authentication with a shared key (HMAC-SHA256, OpenSSL). A signed packet is
// the encoded packet with one more field at the end: `,"auth":"<64 hex>"}`, the HMAC of the
// packet as it was without it. A receiver with a key accepts only packets whose tag verifies
// (constant-time comparison); replays are already refused by session and sequence (stale,
// duplicate, or a session left behind). Without a key nothing changes: the field is ignored.
//
// A key file holds at least 16 bytes (e.g. `head -c 32 /dev/urandom | base64 > duet.key`); its
// whole content, less a trailing newline, is the key. Give both ends the same file.
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace protocol::v1 {

struct Key {
  std::vector<unsigned char> bytes;
  // Throws duet::Error naming the file (unreadable, shorter than 16 bytes).
  static Key load(const std::filesystem::path& path);
};

std::string sign(const std::string& packet, const Key& key);

enum class AuthVerdict { kOk, kMissing, kBad };
// On kOk, *body is the packet as signed (without its auth field).
AuthVerdict verify(std::string_view datagram, const Key& key, std::string* body);

}  // namespace protocol::v1
