#include "util/progress.h"

#include <cstdio>

namespace hsure {

Progress::Progress(std::string label, long total, bool enabled)
    : label_(std::move(label)), total_(total), enabled_(enabled), start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

double Progress::rate_per_second() const {
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  return s > 0 ? done_ / s : 0.0;
}

void Progress::step(long n) {
  done_ += n;
  const auto now = std::chrono::steady_clock::now();
  if (enabled_ && (now - last_draw_ > std::chrono::milliseconds(250) || done_ == total_)) {
    last_draw_ = now;
    draw();
  }
}

void Progress::finish() {
  if (enabled_) std::fputc('\n', stderr);
}

void Progress::draw() {
  const double rate = rate_per_second();
  const double eta = rate > 0 ? (total_ - done_) / rate : 0.0;
  const int width = 30, filled = total_ > 0 ? static_cast<int>(width * done_ / total_) : width;
  std::string bar(filled, '#');
  bar.resize(width, '.');
  std::fprintf(stderr, "\r%s [%s] %ld/%ld  %.2f/s  ETA %.0fs ", label_.c_str(), bar.c_str(), done_, total_, rate, eta);
  std::fflush(stderr);
}

}  // namespace hsure
