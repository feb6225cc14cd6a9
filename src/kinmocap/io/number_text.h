// File: number_text.h
// -----------------------------------------------------------------------------
// Fixed-point numbers for the text exports (BVH, TRC, MOT): printf's "%.*f", with -0.0 written as 0.
//
// Example:
//   std::string row;
//   AppendFixed(&row, 12.3456, 3);  // "12.346"
#pragma once

#include <cstdio>
#include <string>

namespace kinmocap {

inline void AppendFixed(std::string* out, double value, int decimals) {
  char buffer[64];
  const int n = std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value == 0.0 ? 0.0 : value);
  out->append(buffer, static_cast<std::size_t>(n > 0 ? n : 0));
}

}  // namespace kinmocap
