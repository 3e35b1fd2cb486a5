// alight's one error model: every hook and every fallible function returns a Status.
//
// A Status is trivially copyable and never allocates: its message lives in a fixed inline
// buffer, so it can be built inside process() on the real-time path. Configuration errors put
// "file:line: key: what" into the message.
#pragma once

#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <string_view>

namespace alight {

enum class StatusCode : unsigned char {
  kOk = 0,
  kInvalidArgument,     // bad configuration or input value
  kNotFound,            // a file, stage, port or key that does not exist
  kOutOfRange,          // a value outside its documented range
  kFailedPrecondition,  // called in the wrong state, or a degenerate input
  kDataLoss,            // corrupt or truncated data
  kResourceExhausted,   // a pool or preallocated capacity is full
  kEndOfStream,         // a source has no more data; not an error
  kInternal,            // a bug
};

const char* to_string(StatusCode code);

class [[nodiscard]] Status {
 public:
  static constexpr std::size_t kMaxMessage = 232;

  constexpr Status() = default;
  Status(StatusCode code, std::string_view message) : code_(code) { set_message(message); }

  static Status ok() { return Status(); }

  // printf-style construction; truncates silently at kMaxMessage characters.
  [[gnu::format(printf, 2, 3)]] static Status make(StatusCode code, const char* fmt, ...) {
    Status s;
    s.code_ = code;
    va_list args;
    va_start(args, fmt);
    std::vsnprintf(s.message_, sizeof(s.message_), fmt, args);
    va_end(args);
    return s;
  }

  bool is_ok() const { return code_ == StatusCode::kOk; }
  explicit operator bool() const { return is_ok(); }
  StatusCode code() const { return code_; }
  const char* message() const { return message_; }

 private:
  void set_message(std::string_view m) {
    const std::size_t n = m.size() < kMaxMessage ? m.size() : kMaxMessage;
    std::memcpy(message_, m.data(), n);
    message_[n] = '\0';
  }

  StatusCode code_ = StatusCode::kOk;
  char message_[kMaxMessage + 1] = {};
};

inline const char* to_string(StatusCode code) {
  switch (code) {
    case StatusCode::kOk:
      return "ok";
    case StatusCode::kInvalidArgument:
      return "invalid argument";
    case StatusCode::kNotFound:
      return "not found";
    case StatusCode::kOutOfRange:
      return "out of range";
    case StatusCode::kFailedPrecondition:
      return "failed precondition";
    case StatusCode::kDataLoss:
      return "data loss";
    case StatusCode::kResourceExhausted:
      return "resource exhausted";
    case StatusCode::kEndOfStream:
      return "end of stream";
    case StatusCode::kInternal:
      return "internal";
  }
  return "unknown";
}

// Returns early from the enclosing function when expr is not ok.
#define ALIGHT_RETURN_IF_ERROR(expr)          \
  do {                                        \
    ::alight::Status _alight_s = (expr);      \
    if (!_alight_s.is_ok()) return _alight_s; \
  } while (0)

}  // namespace alight
