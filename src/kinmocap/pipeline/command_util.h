// File: command_util.h
// -----------------------------------------------------------------------------
// Small helpers shared by the command implementations (commands.cc,
// board_commands.cc): wall-clock timing, fixed-point formatting, and Guard(),
// which turns a precondition violation (THROW_CHECK in an options' Check())
// into the Status the CLI prints as its one error line. Internal to pipeline/.
//
// Example:
//   const internal::Clock::time_point start = internal::Clock::now();
//   return internal::Guard("fuse", [&]() -> Status {
//     out << "took " << internal::Fixed(internal::SecondsSince(start), 2) << " s\n";
//     return Status::Ok();
//   });
#pragma once

#include "kinmocap/util/status.h"

#include <chrono>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <string_view>

namespace kinmocap::internal {

using Clock = std::chrono::steady_clock;

inline double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// `value` with `decimals` digits after the point ("%.*f").
inline std::string Fixed(double value, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  return buffer;
}

// Runs `body` (returning Status), turning std::invalid_argument (THROW_CHECK) into
// InvalidArgument "<context>: <what>".
template <typename F>
Status Guard(std::string_view context, F&& body) {
  try {
    return body();
  } catch (const std::invalid_argument& e) {
    return InvalidArgumentError(std::string(context) + ": " + e.what());
  }
}

}  // namespace kinmocap::internal
