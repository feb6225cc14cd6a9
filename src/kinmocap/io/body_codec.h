// File: body_codec.h
// -----------------------------------------------------------------------------
// The binary encoding of one tracked body (Body, skeleton/body.h) shared by
// every kinmocap file that stores bodies: the .kmbs body stream
// (io/body_stream.h, per frame record) and the session file
// (io/session_store.h, the `frames.bodies` blob). Little-endian, IEEE-754
// binary32 floats stored bit for bit, so a body reads back exactly.
//
// Layout of one body (kBodyStreamBodyBytes = 932 bytes):
//   offset  size  field
//   0       4     u32 id (K4ABT body id; 0xFFFFFFFF = invalid)
//   4       32 x 29  joints in SDK order (skeleton/joints.h), each:
//                 f32 x, y, z (mm), f32 w, x, y, z (orientation quaternion),
//                 u8 confidence (0 NONE .. 3 HIGH)
//
// Decoding checks the confidence (0..3) and that every number is finite, and
// says which joint and which byte of the body record failed; the caller adds
// the file, row or frame.
//
// Example:
//   std::string bytes(kBodyStreamBodyBytes, '\0');
//   internal::EncodeBody(body, reinterpret_cast<unsigned char*>(bytes.data()));
//   Body back;
//   if (auto error = internal::DecodeBody(reinterpret_cast<const unsigned char*>(bytes.data()), &back))
//     return InvalidArgumentError("body: " + error->message);
#pragma once

#include "kinmocap/skeleton/body.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>

namespace kinmocap {

// Bytes of one body record: u32 id + 32 x (7 x f32 + u8).
inline constexpr std::size_t kBodyStreamBodyBytes = 4 + 32 * (7 * 4 + 1);

namespace internal {

// ----------------------------------------------------------------------------- little-endian access.
template <typename T>
T ByteSwap(T value) {
  auto bytes = std::bit_cast<std::array<unsigned char, sizeof(T)>>(value);
  std::reverse(bytes.begin(), bytes.end());
  return std::bit_cast<T>(bytes);
}

template <typename T>
T LoadLe(const unsigned char* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));
  if constexpr (std::endian::native == std::endian::big) value = ByteSwap(value);
  return value;
}

template <typename T>
unsigned char* StoreLe(unsigned char* p, T value) {
  if constexpr (std::endian::native == std::endian::big) value = ByteSwap(value);
  std::memcpy(p, &value, sizeof(T));
  return p + sizeof(T);
}

inline float LoadF32(const unsigned char* p) { return std::bit_cast<float>(LoadLe<std::uint32_t>(p)); }
inline unsigned char* StoreF32(unsigned char* p, float value) {
  return StoreLe<std::uint32_t>(p, std::bit_cast<std::uint32_t>(value));
}
inline double LoadF64(const unsigned char* p) { return std::bit_cast<double>(LoadLe<std::uint64_t>(p)); }
inline unsigned char* StoreF64(unsigned char* p, double value) {
  return StoreLe<std::uint64_t>(p, std::bit_cast<std::uint64_t>(value));
}

// Writes kBodyStreamBodyBytes bytes at p; returns p + kBodyStreamBodyBytes. Precondition: confidences
// 0..3 (what ValidateBodyStream checks).
unsigned char* EncodeBody(const Body& body, unsigned char* p);

struct BodyDecodeError {
  int joint = 0;                 // joint index (SDK order)
  std::size_t byte_in_body = 0;  // offset of the failing value in the body record
  std::string message;           // "joint NAME: confidence 7 not in 0..3", "joint NAME: ... not finite"
};
// Reads kBodyStreamBodyBytes bytes from p (the caller checked they exist) into *body.
std::optional<BodyDecodeError> DecodeBody(const unsigned char* p, Body* body);

}  // namespace internal
}  // namespace kinmocap
