// libFuzzer target for the k4abt semicolon CSV reader (io/k4abt_csv_reader.h): ParseK4abtCsv must
// never crash, and whatever it accepts must hold valid values and survive FormatK4abtCsv -> parse.
// Input: the positions text, optionally followed by a NUL byte and the orientations text.
#include "kinmocap/io/k4abt_csv_reader.h"

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <optional>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  const std::size_t split = input.find('\0');
  const std::string_view positions = input.substr(0, split);
  const std::optional<std::string_view> orientations =
      split == std::string_view::npos ? std::nullopt
                                      : std::optional<std::string_view>(input.substr(split + 1));
  const kinmocap::StatusOr<kinmocap::DeviceStream> stream =
      kinmocap::ParseK4abtCsv(positions, orientations, "fuzz_positions.csv");
  if (!stream.ok()) {
    if (stream.status().message().empty()) std::abort();
    return 0;
  }
  for (const kinmocap::BodyFrame& frame : stream->frames) {
    for (const kinmocap::Body& body : frame.bodies) {
      for (const kinmocap::Joint& joint : body.joints) {
        if (!joint.position_mm.allFinite() || static_cast<int>(joint.confidence) > 3) std::abort();
        if (std::abs(joint.orientation.norm() - 1.0f) > 1e-3f) std::abort();
      }
    }
  }
  const kinmocap::K4abtCsvText text = kinmocap::FormatK4abtCsv(*stream);
  const kinmocap::StatusOr<kinmocap::DeviceStream> back =
      kinmocap::ParseK4abtCsv(text.positions, text.orientations, "rewritten_positions.csv");
  if (!back.ok() || back->frames.size() != stream->frames.size()) std::abort();
  for (std::size_t f = 0; f < back->frames.size(); ++f) {
    if (back->frames[f].bodies.size() != stream->frames[f].bodies.size() ||
        back->frames[f].device_timestamp != stream->frames[f].device_timestamp) {
      std::abort();
    }
  }
  return 0;
}
