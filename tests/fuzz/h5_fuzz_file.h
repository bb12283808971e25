// Writes an HDF5 file from a declared layout and a byte stream that decides,
// dataset by dataset and attribute by attribute, whether each is written as
// declared (byte 0) or absent, of another type class, rank or size, filled
// with NaN or out-of-range values; then optionally damages the file's bytes
// (overwrites, truncation). The hostile-file generator of the fuzz suite.
#pragma once

#include <string>
#include <vector>

#include "fuzz_input.h"

namespace hsure::fuzz {

struct MapSpec {
  std::string name;  // "/truth/phase"
  char type;         // 'u' uint8, 'i' int32, 'U' uint64, 'f' float32, 's' variable-length string
  std::string dims;  // letters of the layout's sizes: S scenes, F frequencies, H, W, 3
  double value;      // the valid fill value
  std::string text;  // the valid string of a string dataset
};

struct AttrSpec {
  std::string name;
  char type;  // 's' string, 'd' float64 array, 'i' int32 array, 'U' uint64 array
  std::vector<double> values;
  std::string text;
};

struct Sizes {
  unsigned long long S = 2, F = 3, H = 4, W = 5;
};

// Sizes from the stream (zero bytes: the defaults above).
Sizes read_sizes(ByteReader& in);
// The layout is written into path; groups named in map names are created.
void write_h5(const std::string& path, ByteReader& in, const Sizes& sizes, const std::vector<MapSpec>& maps,
              const std::vector<AttrSpec>& attrs);
// Byte damage driven by the stream: up to 7 overwrites, then maybe a truncation.
void damage_file(const std::string& path, ByteReader& in);

}  // namespace hsure::fuzz
