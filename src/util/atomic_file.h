#pragma once
// Files are written under a temporary name in the destination folder and
// renamed at the end, so an interrupted run never leaves a half-written file
// under the final name.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace hsure {

// Writes bytes to path atomically; creates missing parent folders.
void write_file_atomic(const std::string& path, const void* data, std::size_t size);
void write_file_atomic(const std::string& path, const std::string& text);

// Calls write(tmp_path) and renames tmp_path to path if it returns without
// throwing; removes tmp_path otherwise. The temporary name keeps path's
// extension so that writers choosing a format by extension still work.
void write_atomic_with(const std::string& path,
                       const std::function<void(const std::string& tmp_path)>& write);

std::vector<std::uint8_t> read_file_bytes(const std::string& path);

}  // namespace hsure
