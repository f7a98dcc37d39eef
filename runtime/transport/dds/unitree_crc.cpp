#include "transport/dds/unitree_crc.hpp"

#include <bit>
#include <cstring>

namespace handoff::dds_transport {

static_assert(std::endian::native == std::endian::little, "the wire CRC is defined over little-endian words");

namespace {

// One word, data bits most significant first: shift the register, then fold the
// outgoing register bit and the incoming data bit into the polynomial.
inline uint32_t crc_step(uint32_t crc, uint32_t word) {
  constexpr uint32_t kPoly = 0x04C11DB7u;
  for (int bit = 31; bit >= 0; --bit) {
    const bool top = (crc & 0x80000000u) != 0;
    crc <<= 1;
    if (top) crc ^= kPoly;
    if ((word >> bit) & 1u) crc ^= kPoly;
  }
  return crc;
}

}  // namespace

uint32_t crc32_words(const uint32_t* words, size_t count) {
  uint32_t crc = 0xFFFFFFFFu;
  for (size_t i = 0; i < count; ++i) crc = crc_step(crc, words[i]);
  return crc;
}

uint32_t crc32_message(const void* data, size_t size) {
  // memcpy per word: no alignment or aliasing assumptions about the message.
  const auto* bytes = static_cast<const unsigned char*>(data);
  uint32_t crc = 0xFFFFFFFFu;
  for (size_t i = 0; i + 1 < size / 4; ++i) {
    uint32_t word;
    std::memcpy(&word, bytes + 4 * i, 4);
    crc = crc_step(crc, word);
  }
  return crc;
}

}  // namespace handoff::dds_transport
