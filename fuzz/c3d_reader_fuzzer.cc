// libFuzzer target for the C3D reader (io/c3d.h): ParseC3d must never crash, whatever it accepts must
// be consistent (one point per frame and label, parameter data of the size its dimensions give), and
// the accepted points must survive C3dToBytes -> ParseC3d (positions bit-exact, validity kept).
#include "kinmocap/io/c3d.h"

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  const kinmocap::StatusOr<kinmocap::C3dFile> c3d = kinmocap::ParseC3d(input, "fuzz.c3d");
  if (!c3d.ok()) {
    if (c3d.status().code() != kinmocap::StatusCode::kInvalidArgument ||
        c3d.status().message().rfind("fuzz.c3d: ", 0) != 0) {
      std::abort();
    }
    return 0;
  }
  const auto frames = static_cast<std::size_t>(c3d->frame_count);
  const auto points = static_cast<std::size_t>(c3d->point_count);
  if (c3d->points.size() != frames * points || c3d->point_labels.size() != points) std::abort();
  if (!c3d->points.empty() &&
      c3d->analog.size() != frames * static_cast<std::size_t>(c3d->header_analog_per_frame)) {
    std::abort();
  }
  for (const kinmocap::C3dParameter& parameter : c3d->parameters) {
    if (parameter.data.size() !=
        parameter.ElementCount() * static_cast<std::size_t>(std::abs(parameter.type))) {
      std::abort();
    }
  }

  kinmocap::C3dWriteInput rewrite;
  for (std::size_t p = 0; p < points; ++p) rewrite.point_labels.push_back("P" + std::to_string(p + 1));
  rewrite.point_rate_hz = c3d->point_rate_hz > 0 && c3d->point_rate_hz <= 1e6 ? c3d->point_rate_hz : 100;
  rewrite.points = c3d->points;
  if (!rewrite.Check().ok()) return 0;  // e.g. non-finite coordinates, more than 65535 frames
  const kinmocap::StatusOr<std::string> bytes = kinmocap::C3dToBytes(rewrite);
  if (!bytes.ok()) return 0;  // labels beyond 255 parameter blocks
  const kinmocap::StatusOr<kinmocap::C3dFile> back = kinmocap::ParseC3d(*bytes, "rewritten.c3d");
  if (!back.ok() || back->points.size() != c3d->points.size()) std::abort();
  for (std::size_t i = 0; i < c3d->points.size(); ++i) {
    const kinmocap::C3dPoint& a = c3d->points[i];
    const kinmocap::C3dPoint& b = back->points[i];
    if (a.valid() != b.valid() || (a.valid() && a.position != b.position)) std::abort();
  }
  return 0;
}
