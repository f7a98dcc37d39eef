// The unitree_hg CRC32: poly 0x04C11DB7, init 0xFFFFFFFF, MSB first, no reflection or
// final xor, fed the message's packed C layout as little-endian 32-bit words with the
// trailing crc word excluded. The robot drops LowCmds whose crc does not match.
#pragma once

#include <cstddef>
#include <cstdint>

namespace handoff::dds_transport {

uint32_t crc32_words(const uint32_t* words, size_t count);
// Over `size` bytes (a multiple of 4) of a packed message, without its last word.
uint32_t crc32_message(const void* data, size_t size);

}  // namespace handoff::dds_transport
