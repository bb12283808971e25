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

// Throws hsure::Error(message) when cond is false.
inline void check(bool cond, const std::string& message) {
  if (!cond) throw Error(message);
}

}  // namespace hsure
