#include "util/atomic_file.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "util/error.h"

namespace fs = std::filesystem;

namespace hsure {

AtomicOutput::AtomicOutput(const std::string& path) : path_(path) {
  const fs::path p(path);
  check(!p.filename().empty(), "'" + path + "' names a folder, not an output file");
  if (!p.parent_path().empty()) {
    std::error_code ec;
    fs::create_directories(p.parent_path(), ec);
    check(!ec, "cannot create the folder '" + p.parent_path().string() + "' for '" + path + "': " + ec.message());
  }
  tmp_ = (p.parent_path() / ("." + p.stem().string() + ".tmp" + std::to_string(::getpid()) + p.extension().string()))
             .string();
}

AtomicOutput::~AtomicOutput() {
  if (committed_) return;
  std::error_code ec;
  fs::remove(tmp_, ec);
}

void AtomicOutput::commit() {
  std::error_code ec;
  fs::rename(tmp_, path_, ec);
  check(!ec, "cannot move the finished '" + path_ + "' into place: " + ec.message());
  committed_ = true;
}

void write_atomic_with(const std::string& path, const std::function<void(const std::string& tmp_path)>& write) {
  AtomicOutput out(path);
  write(out.tmp());
  out.commit();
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

RunLock::RunLock(const std::string& dir) {
  const std::string path = (fs::path(dir) / ".lock").string();
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  check(fd_ >= 0, "cannot create '" + path + "': check that '" + dir + "' is writable");
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd_);
    fd_ = -1;
    throw Error("'" + dir + "' is in use by another process (it holds " + path +
                "): wait for it to finish, or choose another output");
  }
}

RunLock::RunLock(RunLock&& other) noexcept : fd_(other.fd_) { other.fd_ = -1; }

RunLock& RunLock::operator=(RunLock&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = other.fd_;
    other.fd_ = -1;
  }
  return *this;
}

RunLock::~RunLock() {
  if (fd_ >= 0) ::close(fd_);
}

bool same_file(const std::string& a, const std::string& b) {
  if (a.empty() || b.empty()) return false;
  std::error_code e1, e2, e3;
  if (fs::exists(a, e1) && fs::exists(b, e2) && fs::equivalent(a, b, e3)) return true;
  const fs::path ca = fs::weakly_canonical(fs::absolute(a), e1), cb = fs::weakly_canonical(fs::absolute(b), e2);
  return !e1 && !e2 && ca == cb;
}

void check_output_is_not_an_input(const std::string& output, const std::vector<std::string>& inputs,
                                  const std::string& what) {
  for (const auto& in : inputs)
    check(!same_file(output, in),
          what + " '" + output + "' is the input '" + in + "': it would be overwritten; choose another output path");
}

}  // namespace hsure
