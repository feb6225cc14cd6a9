// Test helper: the value of every `prefix"..."` in a text (prefix ends with the opening quote), found with
// std::string::find — not std::regex: GCC 12 warns inside <regex> under the sanitizers' -O1 and -Werror.
#pragma once

#include <string>
#include <vector>

namespace kinmocap {

inline std::vector<std::string> QuotedAfter(const std::string& text, const std::string& prefix) {
  std::vector<std::string> values;
  for (std::size_t at = text.find(prefix); at != std::string::npos; at = text.find(prefix, at + 1)) {
    const std::size_t start = at + prefix.size();
    const std::size_t end = text.find('"', start);
    if (end == std::string::npos) break;
    values.push_back(text.substr(start, end - start));
  }
  return values;
}

}  // namespace kinmocap
