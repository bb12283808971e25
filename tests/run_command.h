#pragma once
// Runs a shell command for the end-to-end CLI tests, capturing its exit code
// and combined output (a log file per test process, since ctest runs tests in parallel).
#include <unistd.h>

#include <sys/wait.h>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>

namespace hsure::test {

struct CommandResult {
  int code;
  std::string output;
};

inline CommandResult run_command(const std::string& args) {
  const std::filesystem::path log =
      std::filesystem::temp_directory_path() / ("hsure_cli_log_" + std::to_string(::getpid()) + ".txt");
  const int status = std::system((args + " > " + log.string() + " 2>&1").c_str());
  std::string output;
  {
    std::ifstream in(log);
    output.assign(std::istreambuf_iterator<char>(in), {});
  }
  std::error_code ignored;
  std::filesystem::remove(log, ignored);
  return {WEXITSTATUS(status), output};
}

}  // namespace hsure::test
