// File: status.h
// -----------------------------------------------------------------------------
// Status and StatusOr<T>: recoverable failures (file, parse, config, device) are
// returned, never thrown. Canonical codes follow Abseil's. Propagate with
// KINMOCAP_RETURN_IF_ERROR / KINMOCAP_ASSIGN_OR_RETURN.
//
// Example:
//   StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(text);
//   if (!calibration.ok()) return calibration.status();
//   Use(*calibration);
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>

namespace kinmocap {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,     // malformed input: a bad field, a value out of range
  kNotFound,            // a file, key, device or track that does not exist
  kFailedPrecondition,  // input valid but unusable here (e.g. too few joint pairs)
  kOutOfRange,          // past the end of data (truncated file)
  kDataLoss,            // corrupt data
  kUnavailable,         // cannot be written / reached now
  kUnimplemented,
  kInternal,
};

std::string_view StatusCodeName(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status Ok() { return Status(); }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // "INVALID_ARGUMENT: message" or "OK".
  std::string ToString() const;

  // Returns a copy with "prefix: " in front of the message (keeps the code).
  Status WithPrefix(std::string_view prefix) const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

inline Status InvalidArgumentError(std::string message) {
  return Status(StatusCode::kInvalidArgument, std::move(message));
}
inline Status NotFoundError(std::string message) { return Status(StatusCode::kNotFound, std::move(message)); }
inline Status FailedPreconditionError(std::string message) {
  return Status(StatusCode::kFailedPrecondition, std::move(message));
}
inline Status OutOfRangeError(std::string message) {
  return Status(StatusCode::kOutOfRange, std::move(message));
}
inline Status DataLossError(std::string message) { return Status(StatusCode::kDataLoss, std::move(message)); }
inline Status UnavailableError(std::string message) {
  return Status(StatusCode::kUnavailable, std::move(message));
}
inline Status UnimplementedError(std::string message) {
  return Status(StatusCode::kUnimplemented, std::move(message));
}
inline Status InternalError(std::string message) { return Status(StatusCode::kInternal, std::move(message)); }

// Holds either a value or a non-OK status.
template <typename T>
class [[nodiscard]] StatusOr {
 public:
  StatusOr(const T& value) : data_(value) {}            // NOLINT(google-explicit-constructor)
  StatusOr(T&& value) : data_(std::move(value)) {}      // NOLINT(google-explicit-constructor)
  StatusOr(Status status) : data_(std::move(status)) {  // NOLINT(google-explicit-constructor)
    if (std::get<Status>(data_).ok()) {
      data_ = Status(StatusCode::kInternal, "StatusOr constructed from an OK status without a value");
    }
  }

  bool ok() const { return std::holds_alternative<T>(data_); }
  Status status() const { return ok() ? Status() : std::get<Status>(data_); }

  const T& value() const& { return std::get<T>(data_); }
  T& value() & { return std::get<T>(data_); }
  T&& value() && { return std::get<T>(std::move(data_)); }
  const T& operator*() const& { return value(); }
  T& operator*() & { return value(); }
  T&& operator*() && { return std::move(*this).value(); }
  const T* operator->() const { return &value(); }
  T* operator->() { return &value(); }

 private:
  std::variant<Status, T> data_;
};

}  // namespace kinmocap

#define KINMOCAP_STATUS_CONCAT_INNER(a, b) a##b
#define KINMOCAP_STATUS_CONCAT(a, b) KINMOCAP_STATUS_CONCAT_INNER(a, b)

#define KINMOCAP_RETURN_IF_ERROR(expr)                   \
  do {                                                   \
    ::kinmocap::Status kinmocap_status_ = (expr);        \
    if (!kinmocap_status_.ok()) return kinmocap_status_; \
  } while (false)

#define KINMOCAP_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                                   \
  if (!tmp.ok()) return tmp.status();                  \
  lhs = std::move(tmp).value()

#define KINMOCAP_ASSIGN_OR_RETURN(lhs, expr) \
  KINMOCAP_ASSIGN_OR_RETURN_IMPL(KINMOCAP_STATUS_CONCAT(kinmocap_statusor_, __LINE__), lhs, expr)
