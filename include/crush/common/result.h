// Result<T>: a value or an Error, for failures that are input, not bugs.
//
// The engine reports recoverable failures (a degenerate hull, a plane that misses a polyhedron,
// a scene field out of range) as values, never by throwing across module boundaries and never
// by crashing. Invariants that only a bug can break are assertions instead.
#pragma once

#include <cassert>
#include <string>
#include <utility>
#include <variant>

namespace crush {

enum class ErrorCode {
  kInvalidArgument,  // the input is outside the allowed range or malformed
  kDegenerate,       // a geometric construction has no valid (non-degenerate) result
  kNotFound,
  kFailedPrecondition,
  kResourceExhausted,
  kInternal,  // numerical breakdown (NaN, divergence) or a broken invariant
};

const char* to_string(ErrorCode code);

struct Error {
  ErrorCode code = ErrorCode::kInternal;
  std::string message;  // says why, in terms of the caller's input

  static Error invalid_argument(std::string message) {
    return {ErrorCode::kInvalidArgument, std::move(message)};
  }
  static Error degenerate(std::string message) {
    return {ErrorCode::kDegenerate, std::move(message)};
  }
  static Error internal(std::string message) { return {ErrorCode::kInternal, std::move(message)}; }
};

template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : state_(std::move(value)) {}      // NOLINT(google-explicit-constructor)
  Result(Error error) : state_(std::move(error)) {}  // NOLINT(google-explicit-constructor)

  bool ok() const { return std::holds_alternative<T>(state_); }
  explicit operator bool() const { return ok(); }

  const T& value() const& {
    assert(ok());
    return std::get<T>(state_);
  }
  T& value() & {
    assert(ok());
    return std::get<T>(state_);
  }
  T&& value() && {
    assert(ok());
    return std::get<T>(std::move(state_));
  }
  const T& operator*() const& { return value(); }
  T& operator*() & { return value(); }
  const T* operator->() const { return &value(); }
  T* operator->() { return &value(); }

  const Error& error() const {
    assert(!ok());
    return std::get<Error>(state_);
  }

 private:
  std::variant<T, Error> state_;
};

}  // namespace crush

namespace crush {

// Status: success or an Error, for operations without a value.
class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Error error) : error_(std::move(error)), failed_(true) {}  // NOLINT

  static Status Ok() { return {}; }
  bool ok() const { return !failed_; }
  explicit operator bool() const { return ok(); }
  const Error& error() const {
    assert(failed_);
    return error_;
  }

 private:
  Error error_;
  bool failed_ = false;
};

}  // namespace crush
