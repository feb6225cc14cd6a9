// libFuzzer target for the offline_processor JSON reader (io/offline_processor_reader.h):
// ParseOfflineProcessorJson must never crash (nor throw), and whatever it accepts must survive
// FormatOfflineProcessorJson -> parse with the same frames, bodies and positions.
#include "kinmocap/io/offline_processor_reader.h"

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  const kinmocap::StatusOr<kinmocap::DeviceStream> stream =
      kinmocap::ParseOfflineProcessorJson(input, "fuzz.json");
  if (!stream.ok()) {
    if (stream.status().message().empty()) std::abort();
    return 0;
  }
  const kinmocap::StatusOr<kinmocap::DeviceStream> back =
      kinmocap::ParseOfflineProcessorJson(kinmocap::FormatOfflineProcessorJson(*stream), "rewritten.json");
  if (!back.ok() || back->frames.size() != stream->frames.size()) std::abort();
  for (std::size_t f = 0; f < back->frames.size(); ++f) {
    const kinmocap::BodyFrame& a = stream->frames[f];
    const kinmocap::BodyFrame& b = back->frames[f];
    if (a.device_timestamp != b.device_timestamp || a.bodies.size() != b.bodies.size()) std::abort();
    for (std::size_t i = 0; i < a.bodies.size(); ++i) {
      if (a.bodies[i].id != b.bodies[i].id) std::abort();
      for (int j = 0; j < kinmocap::kNumJoints; ++j) {
        if (a.bodies[i].joints[j].position_mm != b.bodies[i].joints[j].position_mm) std::abort();
      }
    }
  }
  return 0;
}
