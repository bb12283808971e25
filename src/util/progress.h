#pragma once
// A progress bar for long work: items done, rate and ETA, redrawn on stderr
// at most a few times per second.
#include <chrono>
#include <string>

namespace hsure {

class Progress {
 public:
  Progress(std::string label, long total, bool enabled = true);
  void step(long n = 1);
  void finish();
  double rate_per_second() const;

 private:
  void draw();
  std::string label_;
  long total_, done_ = 0;
  bool enabled_;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace hsure
