#pragma once
// The one way our executables end on a failure: whatever escapes the body
// (hsure::Error, an HDF5 exception, which is not a std::exception, a LibTorch
// error with its C++ backtrace, an allocation failure) is logged as one
// readable line and the process exits with code 1, never by std::terminate.
#include <functional>
#include <string>

namespace hsure {

// Runs body and returns its exit code; when something escapes it, logs it
// and ends the process with exit code 1 at once (std::_Exit, after flushing
// the logs).
int guarded_main(const std::function<int()>& body);

// LibTorch's messages carry "Exception raised from ... frame #0 ..." after
// the text meant for a user: that part is cut.
std::string without_backtrace(const std::string& message);

}  // namespace hsure
