#pragma once
// The folder for one test process's files, <temporary folder>/<prefix>_<pid>
// (ctest runs the tests as parallel processes, each with its own folder),
// removed with everything in it when the process's tests end: the suite
// left about 1.3 GB behind per run before. Call it at namespace scope, so
// that the removal is registered before the tests run.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>
#include <utility>

namespace hsure::test {

inline std::filesystem::path scratch_dir(const std::string& prefix) {
  class Remove : public ::testing::Environment {
   public:
    explicit Remove(std::filesystem::path dir) : dir_(std::move(dir)) {}
    void TearDown() override {
      std::error_code ignored;  // a test that already removed it
      std::filesystem::remove_all(dir_, ignored);
    }

   private:
    std::filesystem::path dir_;
  };
  auto dir = std::filesystem::temp_directory_path() / (prefix + "_" + std::to_string(::getpid()));
  ::testing::AddGlobalTestEnvironment(new Remove(dir));
  return dir;
}

}  // namespace hsure::test
