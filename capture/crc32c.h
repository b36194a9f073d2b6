// CRC-32C (Castagnoli), the checksum of every frame-store chunk. Uses the SSE4.2
// instruction where the CPU has it (several GB/s, so checksumming does not slow
// recording down) and a table-driven fallback elsewhere; both give the same value.
#pragma once
#include <cstddef>
#include <cstdint>

namespace mocap::capture {

// Extends `crc` (0 to start) over `n` bytes.
uint32_t Crc32c(const void* data, size_t n, uint32_t crc = 0);

}  // namespace mocap::capture
