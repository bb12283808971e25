#pragma once
// The code version every output records (datasets, runs, checkpoints,
// predictions, reports) and every tool prints with --version, so that a
// result can be traced to the code that made it. Defined in a file generated
// at build time (cmake/version_info.cmake); its library, hsure_version, has
// no dependencies, so that the torch-only targets of the GPU check use it too.
#include <string>

namespace hsure {

// The project version (CMake's project(VERSION)).
const char* version();
// The git commit of the source tree at build time, "-dirty" appended when
// tracked files differed from it; "unknown" when built outside a git checkout.
const char* git_commit();

// "hsure 0.1.0 (commit 0123abcd...)": what --version prints.
inline std::string version_line() { return std::string("hsure ") + version() + " (commit " + git_commit() + ")"; }

}  // namespace hsure
