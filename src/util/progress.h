#pragma once
// A progress bar for long work: items done, rate and ETA, redrawn on stderr
// at most four times a second. Header-only, so torch-only targets can use it.
#include <chrono>
#include <cstdio>
#include <string>

namespace hsure {

class Progress {
 public:
  Progress(std::string label, long total, bool enabled = true)
      : label_(std::move(label)), total_(total), enabled_(enabled), start_(std::chrono::steady_clock::now()),
        last_draw_(start_) {}

  void step(long n = 1, const std::string& note = "") {
    done_ += n;
    const auto now = std::chrono::steady_clock::now();
    if (enabled_ && (now - last_draw_ > std::chrono::milliseconds(250) || done_ == total_)) {
      last_draw_ = now;
      draw(note);
    }
  }
  void finish() {
    if (enabled_) std::fputc('\n', stderr);
  }
  double rate_per_second() const {
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    return s > 0 ? done_ / s : 0.0;
  }

 private:
  void draw(const std::string& note) {
    const double rate = rate_per_second();
    const double eta = rate > 0 ? (total_ - done_) / rate : 0.0;
    const int width = 30, filled = total_ > 0 ? static_cast<int>(width * done_ / total_) : width;
    std::string bar(filled, '#');
    bar.resize(width, '.');
    std::fprintf(stderr, "\r%s [%s] %ld/%ld  %.2f/s  ETA %.0fs %s", label_.c_str(), bar.c_str(), done_, total_, rate, eta,
                 note.c_str());
    std::fflush(stderr);
  }
  std::string label_;
  long total_, done_ = 0;
  bool enabled_;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace hsure
