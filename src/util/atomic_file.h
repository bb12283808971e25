#pragma once
// Files are written under a temporary name in the destination folder and
// renamed at the end, so an interrupted or failed run never leaves a
// half-written file under the final name. Every writer goes through
// AtomicOutput: one naming convention (".NAME.tmp<pid>.EXT", the extension
// kept for writers that choose a format by it, the pid so that two writers
// of one path never share a temporary file), removed on any failure.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace hsure {

class AtomicOutput {
 public:
  // Creates missing parent folders; the temporary file itself is the writer's.
  explicit AtomicOutput(const std::string& path);
  // Removes the temporary file unless commit() succeeded. Never throws.
  ~AtomicOutput();
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;
  const std::string& path() const { return path_; }
  const std::string& tmp() const { return tmp_; }
  // Renames the temporary file to the final name (replacing an older file).
  void commit();

 private:
  std::string path_, tmp_;
  bool committed_ = false;
};

// Calls write(tmp_path) and renames tmp_path to path if it returns without
// throwing; removes tmp_path otherwise.
void write_atomic_with(const std::string& path, const std::function<void(const std::string& tmp_path)>& write);

// Writes bytes to path atomically; a short write (full disk) throws.
void write_file_atomic(const std::string& path, const void* data, std::size_t size);
void write_file_atomic(const std::string& path, const std::string& text);

std::vector<std::uint8_t> read_file_bytes(const std::string& path);

// An exclusive lock on a folder (flock on DIR/.lock), held while the object
// lives: a second writer of the same run fails at once with a message instead
// of interleaving its records with the first's.
class RunLock {
 public:
  RunLock() = default;
  explicit RunLock(const std::string& dir);
  RunLock(RunLock&& other) noexcept;
  RunLock& operator=(RunLock&& other) noexcept;
  ~RunLock();

 private:
  int fd_ = -1;
};

// Whether two paths name one file: the same existing file under any
// spelling ("./a.h5", "a/../a.h5", a link), or, for a file not yet there,
// the same normalised absolute path.
bool same_file(const std::string& a, const std::string& b);

// Refuses an output path that names one of the inputs (the same file under
// another spelling, "./a.h5" or a link, included), before anything is written:
// `what` names the output's flag in the message (e.g. "--out").
void check_output_is_not_an_input(const std::string& output, const std::vector<std::string>& inputs,
                                  const std::string& what = "--out");

}  // namespace hsure
