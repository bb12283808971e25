#include "util/atomic_file.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "util/error.h"

namespace fs = std::filesystem;

namespace hsure {

namespace {
std::string temporary_name(const std::string& path) {
  const fs::path p(path);
  const std::string stem = p.stem().string();
  const std::string ext = p.extension().string();
  return (p.parent_path() / ("." + stem + ".tmp" + std::to_string(::getpid()) + ext)).string();
}
}  // namespace

void write_atomic_with(const std::string& path,
                       const std::function<void(const std::string& tmp_path)>& write) {
  const fs::path p(path);
  if (!p.parent_path().empty()) fs::create_directories(p.parent_path());
  const std::string tmp = temporary_name(path);
  try {
    write(tmp);
    fs::rename(tmp, path);
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
}

void write_file_atomic(const std::string& path, const void* data, std::size_t size) {
  write_atomic_with(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    check(out.good(), "cannot open '" + tmp + "' for writing: check that the folder is writable");
    out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
    out.close();
    check(out.good(), "writing '" + path + "' failed (disk full?)");
  });
}

void write_file_atomic(const std::string& path, const std::string& text) {
  write_file_atomic(path, text.data(), text.size());
}

std::vector<std::uint8_t> read_file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  check(in.good(), "cannot open '" + path + "': check the path");
  return std::vector<std::uint8_t>(std::istreambuf_iterator<char>(in), {});
}

}  // namespace hsure
