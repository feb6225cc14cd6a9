// libFuzzer target for the blob decoders of the session file (io/session_store.h internal::Decode*Blob):
// they must never crash or read out of bounds, and whatever one accepts must re-encode to the same bytes
// (the encodings are exact). The first byte of the input picks the decoder (mod 5), the rest is the blob.
// Seed corpus: fuzz/corpus/session_blobs/ (one valid blob of each kind, as a session file stores it).
#include "kinmocap/io/session_store.h"

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string_view blob(reinterpret_cast<const char*>(data) + 1, size - 1);
  namespace internal = kinmocap::internal;
  switch (data[0] % 5) {
    case 0: {
      std::vector<kinmocap::Body> bodies;
      if (internal::DecodeBodiesBlob(blob, &bodies).ok() && internal::EncodeBodiesBlob(bodies) != blob) {
        __builtin_trap();
      }
      break;
    }
    case 1: {
      std::vector<kinmocap::FusedBody> bodies;
      if (internal::DecodeFusedBodiesBlob(blob, &bodies).ok() &&
          internal::EncodeFusedBodiesBlob(bodies) != blob) {
        __builtin_trap();
      }
      break;
    }
    case 2: {
      std::vector<kinmocap::LiveImuSample> samples;
      if (internal::DecodeImuBlob(blob, 1, &samples).ok() && internal::EncodeImuBlob(samples) != blob) {
        __builtin_trap();
      }
      break;
    }
    case 3: {
      std::vector<std::int64_t> sequence;
      if (internal::DecodeSequenceBlob(blob, &sequence).ok() &&
          internal::EncodeSequenceBlob(sequence) != blob) {
        __builtin_trap();
      }
      break;
    }
    default: {
      const kinmocap::StatusOr<kinmocap::FactoryCalibration> calibration =
          internal::DecodeFactoryCalibrationBlob(blob);
      if (calibration.ok() && internal::EncodeFactoryCalibrationBlob(*calibration) != blob) __builtin_trap();
      break;
    }
  }
  return 0;
}
