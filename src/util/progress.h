#pragma once
// Progress of long work: items done, rate and ETA on stderr. On a terminal a
// bar redrawn in place at most four times a second; anywhere else (a log
// file, CI) a plain line at most every few seconds and one at the end, so that
// a log holds short readable lines instead of thousands of carriage-return
// redraws. Header-only, so torch-only targets can use it.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <string>

namespace hsure {

class Progress {
 public:
  // Seconds between plain lines when stderr is not a terminal.
  static constexpr double kPlainIntervalS = 5.0;

  Progress(std::string label, long total, bool enabled = true)
      : Progress(std::move(label), total, enabled, isatty(fileno(stderr)) != 0) {}
  // `terminal` chooses the bar (true) or the plain lines (false); tests use it.
  Progress(std::string label, long total, bool enabled, bool terminal)
      : label_(std::move(label)),
        total_(total),
        enabled_(enabled),
        terminal_(terminal),
        start_(std::chrono::steady_clock::now()),
        last_draw_(start_) {}

  void step(long n = 1, const std::string& note = "") {
    done_ += n;
    if (!enabled_) return;
    const auto now = std::chrono::steady_clock::now();
    const auto interval =
        terminal_ ? std::chrono::duration<double>(0.25) : std::chrono::duration<double>(kPlainIntervalS);
    if (now - last_draw_ > interval || done_ == total_) {
      last_draw_ = now;
      draw(note);
    }
  }
  void finish() {
    if (enabled_ && terminal_) std::fputc('\n', stderr);
  }
  double rate_per_second() const {
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    return s > 0 ? done_ / s : 0.0;
  }

 private:
  void draw(const std::string& note) {
    const double rate = rate_per_second();
    const double eta = rate > 0 ? (total_ - done_) / rate : 0.0;
    if (terminal_) {
      const int width = 30, filled = total_ > 0 ? static_cast<int>(width * done_ / total_) : width;
      std::string bar(filled, '#');
      bar.resize(width, '.');
      std::fprintf(stderr, "\r%s [%s] %ld/%ld  %.2f/s  ETA %.0fs %s", label_.c_str(), bar.c_str(), done_, total_, rate,
                   eta, note.c_str());
    } else {
      const int percent = total_ > 0 ? static_cast<int>(100 * done_ / total_) : 100;
      std::fprintf(stderr, "%s: %ld/%ld (%d%%), %.2f/s, ETA %.0fs%s%s\n", label_.c_str(), done_, total_, percent, rate,
                   eta, note.empty() ? "" : ", ", note.c_str());
    }
    std::fflush(stderr);
  }
  std::string label_;
  long total_, done_ = 0;
  bool enabled_, terminal_;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace hsure
