// libFuzzer target for the fused stream reader (io/fused_stream.h, ParseFusedStream): never crash;
// a stream it accepts has non-negative, strictly increasing timestamps and no joint with a
// confidence but a non-finite position (the drop rules), and writes out to JSON Lines that it
// accepts again with the same frames and no further drops.
#include "kinmocap/io/fused_stream.h"

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  std::vector<std::string> warnings;
  const kinmocap::StatusOr<kinmocap::FusedSession> session =
      kinmocap::ParseFusedStream(text, "fuzz.jsonl", {}, &warnings);
  if (!session.ok()) return 0;
  for (std::size_t f = 0; f < session->frames.size(); ++f) {
    const kinmocap::FusedFrame& frame = session->frames[f];
    if (frame.timestamp.count() < 0) __builtin_trap();
    if (f > 0 && frame.timestamp <= session->frames[f - 1].timestamp) __builtin_trap();
    for (const kinmocap::FusedBody& body : frame.bodies) {
      for (const kinmocap::FusedJoint& joint : body.joints) {
        if (joint.confidence != kinmocap::Confidence::kNone && !joint.position_mm.allFinite())
          __builtin_trap();
      }
    }
  }
  if (!kinmocap::ValidateFusedSession(*session).ok()) __builtin_trap();
  std::vector<std::string> again_warnings;
  const kinmocap::StatusOr<kinmocap::FusedSession> again = kinmocap::ParseFusedStream(
      kinmocap::FusedSessionToJsonLines(*session), "again.jsonl", {}, &again_warnings);
  if (!again.ok() || again->frames.size() != session->frames.size() || !again_warnings.empty())
    __builtin_trap();
  return 0;
}
