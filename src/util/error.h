#pragma once
// One exception type for every library error, so executables can catch it,
// log the message and exit non-zero. Messages say what was wrong and what to do.
#include <stdexcept>
#include <string>

namespace hsure {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

// Throws hsure::Error(message) when cond is false: for what a user can fix.
inline void check(bool cond, const std::string& message) {
  if (!cond) throw Error(message);
}

// For our own invariants: a failure is a bug, reported with where it is.
inline void check_internal(bool cond, const std::string& message, const char* file, int line) {
  if (!cond)
    throw Error("internal error at " + std::string(file) + ":" + std::to_string(line) + ": " + message +
                " (please report it with the command that gave it)");
}

}  // namespace hsure

#define HSURE_CHECK(cond, message) ::hsure::check_internal((cond), (message), __FILE__, __LINE__)

namespace hsure {}  // namespace hsure
