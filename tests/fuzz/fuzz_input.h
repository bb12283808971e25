// The fuzz harnesses' view of their input (docs/reliability.md): a stream of
// bytes read as small choices. An exhausted stream reads as zeros, and zero
// is always the valid choice, so a short input describes a valid file and
// libFuzzer's mutations walk away from it one field at a time. No libFuzzer
// header is needed: the same harnesses build with GCC for the corpus replay.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>

namespace hsure::fuzz {

class ByteReader {
 public:
  ByteReader(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  std::uint8_t u8() { return pos_ < size_ ? data_[pos_++] : 0; }
  std::uint32_t u32() {
    std::uint32_t v = 0;
    for (int k = 0; k < 4; ++k) v = (v << 8) | u8();
    return v;
  }
  // A choice in [0, n): 0 when the input has run out.
  int pick(int n) { return u8() % n; }
  std::string rest() {
    std::string s(reinterpret_cast<const char*>(data_) + pos_, size_ - pos_);
    pos_ = size_;
    return s;
  }

 private:
  const std::uint8_t* data_;
  std::size_t size_, pos_ = 0;
};

// One scratch folder per process, removed at exit: the readers under test
// take paths, so every input becomes a file first.
inline const std::filesystem::path& scratch_dir() {
  static const struct Dir {
    std::filesystem::path path;
    Dir() {
      const char* base = std::getenv("TMPDIR");
      path = std::filesystem::path(base && *base ? base : "/tmp") / ("hsure_fuzz_" + std::to_string(::getpid()));
      std::filesystem::create_directories(path);
    }
    ~Dir() {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
  } dir;
  return dir.path;
}

}  // namespace hsure::fuzz
