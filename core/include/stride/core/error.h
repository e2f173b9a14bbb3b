#pragma once

// Error types and checks shared by every module.
//
// Three kinds of check, each with its purpose:
//  - STRIDE_THROW_INPUT / InputError: bad caller input (a file, a config key,
//    a map, a weights file, a command-line flag). The message names the
//    offending thing and what was expected. The CLI maps it to exit code 2.
//  - STRIDE_CHECK: an internal invariant, always on; a failure is a bug and
//    throws InternalError (exit code 1).
//  - STRIDE_DCHECK: a costly invariant, checked in debug builds only.

#include <sstream>
#include <stdexcept>
#include <string>

namespace stride {

/// Bad input from a user or caller. what() is a complete, user-facing message.
class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& message) : std::runtime_error(message) {}
};

/// A broken internal invariant: a bug in stride, not in the input.
class InternalError : public std::logic_error {
 public:
  explicit InternalError(const std::string& message) : std::logic_error(message) {}
};

namespace internal {
[[noreturn]] void ThrowInternal(const char* condition, const char* file, int line,
                                const std::string& detail);
}  // namespace internal

}  // namespace stride

/// Throws stride::InputError with a message assembled by stream insertion:
///   STRIDE_THROW_INPUT("map.npz: 'resolution' must be > 0, got " << r);
#define STRIDE_THROW_INPUT(stream_expr)            \
  do {                                             \
    std::ostringstream stride_msg_;                \
    stride_msg_ << stream_expr;                    \
    throw ::stride::InputError(stride_msg_.str()); \
  } while (false)

/// Always-on internal invariant.
#define STRIDE_CHECK(condition)                                                              \
  do {                                                                                       \
    if (!(condition)) ::stride::internal::ThrowInternal(#condition, __FILE__, __LINE__, ""); \
  } while (false)

/// Always-on internal invariant with a streamed detail message.
#define STRIDE_CHECK_MSG(condition, stream_expr)                                            \
  do {                                                                                      \
    if (!(condition)) {                                                                     \
      std::ostringstream stride_msg_;                                                       \
      stride_msg_ << stream_expr;                                                           \
      ::stride::internal::ThrowInternal(#condition, __FILE__, __LINE__, stride_msg_.str()); \
    }                                                                                       \
  } while (false)

#ifndef NDEBUG
#define STRIDE_DCHECK(condition) STRIDE_CHECK(condition)
#else
#define STRIDE_DCHECK(condition) \
  do {                           \
  } while (false)
#endif
