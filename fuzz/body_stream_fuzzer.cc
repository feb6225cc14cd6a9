// libFuzzer target for the body stream reader (io/body_stream.h): ParseBodyStream must never
// crash, and whatever it accepts must be valid and re-encode to a stream that reads back.
// Inputs whose first byte is odd get their checksums repaired first (the input minus that
// byte is parsed), so the fuzzer also reaches the header and value checks behind the CRCs.
#include "kinmocap/io/body_stream.h"

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

namespace {

std::uint32_t LoadU32(const std::string& bytes, std::size_t offset) {
  std::uint32_t value = 0;
  for (int i = 3; i >= 0; --i) value = (value << 8) | static_cast<unsigned char>(bytes[offset + i]);
  return value;
}

void StoreU32(std::string& bytes, std::size_t offset, std::uint32_t value) {
  for (int i = 0; i < 4; ++i) bytes[offset + i] = static_cast<char>((value >> (8 * i)) & 0xFF);
}

// Walks the layout as far as the bytes allow and rewrites every checksum to match.
void RepairChecksums(std::string& bytes) {
  if (bytes.size() < 24) return;
  const std::size_t header_end = 20 + static_cast<std::size_t>(LoadU32(bytes, 16));
  if (header_end > bytes.size() || bytes.size() - header_end < 4) return;
  StoreU32(bytes, header_end, kinmocap::internal::Crc32(std::string_view(bytes).substr(0, header_end)));
  std::size_t offset = header_end + 4;
  while (bytes.size() - offset >= 16) {
    const std::uint32_t body_count = LoadU32(bytes, offset + 8);
    if (body_count > 32) return;
    const std::size_t length = 12 + body_count * kinmocap::kBodyStreamBodyBytes;
    if (bytes.size() - offset < length + 4) return;
    StoreU32(
        bytes, offset + length, kinmocap::internal::Crc32(std::string_view(bytes).substr(offset, length)));
    offset += length + 4;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::string_view input(reinterpret_cast<const char*>(data), size);
  std::string repaired;
  if (!input.empty() && (static_cast<unsigned char>(input[0]) & 1u) != 0) {
    repaired.assign(input.substr(1));
    RepairChecksums(repaired);
    input = repaired;
  }
  const kinmocap::StatusOr<kinmocap::DeviceStream> stream = kinmocap::ParseBodyStream(input, "fuzz.kmbs");
  if (!stream.ok()) return 0;
  if (!kinmocap::ValidateBodyStream(*stream).ok()) __builtin_trap();
  const std::string again = kinmocap::SerializeBodyStream(*stream);
  if (!kinmocap::ParseBodyStream(again, "again.kmbs").ok()) __builtin_trap();
  return 0;
}
