// File: check.h
// -----------------------------------------------------------------------------
// Precondition checks for public functions and options structs: THROW_CHECK*
// throws std::invalid_argument with the failed expression, file and line, and an
// optional message. The CLI catches these, prints one line and exits non-zero.
//
// Example:
//   void SyncOptions::Check() const {
//     THROW_CHECK_GT(match_tolerance_us, 0, "match tolerance must be positive");
//   }
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace kinmocap::internal {

[[noreturn]] inline void ThrowCheckFailure(const char* file, int line, const std::string& what) {
  std::ostringstream out;
  out << what << " (" << file << ":" << line << ")";
  throw std::invalid_argument(out.str());
}

template <typename A, typename B>
std::string CheckOpMessage(const char* expr, const A& a, const B& b, const std::string& message) {
  std::ostringstream out;
  out << "check failed: " << expr << " [" << a << " vs " << b << "]";
  if (!message.empty()) out << ": " << message;
  return out.str();
}

inline std::string CheckMessage(const char* expr, const std::string& message) {
  std::string out = std::string("check failed: ") + expr;
  if (!message.empty()) out += ": " + message;
  return out;
}

}  // namespace kinmocap::internal

#define THROW_CHECK(cond, ...)                                                                      \
  do {                                                                                              \
    if (!(cond)) {                                                                                  \
      ::kinmocap::internal::ThrowCheckFailure(                                                      \
          __FILE__, __LINE__, ::kinmocap::internal::CheckMessage(#cond, std::string(__VA_ARGS__))); \
    }                                                                                               \
  } while (false)

#define KINMOCAP_THROW_CHECK_OP(op, a, b, ...)                                         \
  do {                                                                                 \
    const auto kinmocap_a_ = (a);                                                      \
    const auto kinmocap_b_ = (b);                                                      \
    if (!(kinmocap_a_ op kinmocap_b_)) {                                               \
      ::kinmocap::internal::ThrowCheckFailure(                                         \
          __FILE__,                                                                    \
          __LINE__,                                                                    \
          ::kinmocap::internal::CheckOpMessage(                                        \
              #a " " #op " " #b, kinmocap_a_, kinmocap_b_, std::string(__VA_ARGS__))); \
    }                                                                                  \
  } while (false)

#define THROW_CHECK_EQ(a, b, ...) KINMOCAP_THROW_CHECK_OP(==, a, b, __VA_ARGS__)
#define THROW_CHECK_NE(a, b, ...) KINMOCAP_THROW_CHECK_OP(!=, a, b, __VA_ARGS__)
#define THROW_CHECK_LT(a, b, ...) KINMOCAP_THROW_CHECK_OP(<, a, b, __VA_ARGS__)
#define THROW_CHECK_LE(a, b, ...) KINMOCAP_THROW_CHECK_OP(<=, a, b, __VA_ARGS__)
#define THROW_CHECK_GT(a, b, ...) KINMOCAP_THROW_CHECK_OP(>, a, b, __VA_ARGS__)
#define THROW_CHECK_GE(a, b, ...) KINMOCAP_THROW_CHECK_OP(>=, a, b, __VA_ARGS__)
