#include "protocol/v1/auth.hpp"

#include <openssl/crypto.h>
#include <openssl/evp.h>

#include <fstream>
#include <iterator>

#include "common/error.hpp"

namespace protocol::v1 {
namespace {
constexpr std::string_view kField = ",\"auth\":\"";
std::string tag(std::string_view body, const Key& key) {
  unsigned char mac[EVP_MAX_MD_SIZE];
  size_t len = 0;
  if (!EVP_Q_mac(nullptr, "HMAC", nullptr, "SHA256", nullptr, key.bytes.data(), key.bytes.size(),
                 reinterpret_cast<const unsigned char*>(body.data()), body.size(), mac, sizeof mac, &len))
    return {};
  static const char* hex = "0123456789abcdef";
  std::string out;
  for (size_t i = 0; i < len; ++i) {
    out += hex[mac[i] >> 4];
    out += hex[mac[i] & 15];
  }
  return out;
}
}  // namespace

Key Key::load(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw duet::Error(path.string() + ": cannot read the key file");
  Key k;
  k.bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  while (!k.bytes.empty() && (k.bytes.back() == '\n' || k.bytes.back() == '\r')) k.bytes.pop_back();
  if (k.bytes.size() < 16)
    throw duet::Error(path.string() + ": a key must hold at least 16 bytes (e.g. head -c 32 /dev/urandom | base64)");
  return k;
}

std::string sign(const std::string& packet, const Key& key) {
  if (packet.empty() || packet.back() != '}') return packet;
  return packet.substr(0, packet.size() - 1) + std::string(kField) + tag(packet, key) + "\"}";
}

AuthVerdict verify(std::string_view d, const Key& key, std::string* body) {
  const auto pos = d.rfind(kField);
  if (pos == std::string_view::npos) return AuthVerdict::kMissing;
  if (pos + kField.size() + 64 + 2 != d.size() || d.substr(d.size() - 2) != "\"}") return AuthVerdict::kBad;
  std::string unsignedPacket(d.substr(0, pos));
  unsignedPacket += '}';
  const std::string expected = tag(unsignedPacket, key);
  if (expected.size() != 64 || CRYPTO_memcmp(expected.data(), d.data() + pos + kField.size(), 64) != 0)
    return AuthVerdict::kBad;
  *body = std::move(unsignedPacket);
  return AuthVerdict::kOk;
}

}  // namespace protocol::v1
