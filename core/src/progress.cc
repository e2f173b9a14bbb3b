#include "stride/core/progress.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>

namespace stride {

std::string FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long s = std::lround(seconds);
  char buf[32];
  if (s < 60) {
    std::snprintf(buf, sizeof(buf), "%ld s", s);
  } else if (s < 3600) {
    std::snprintf(buf, sizeof(buf), "%ld:%02ld", s / 60, s % 60);
  } else {
    std::snprintf(buf, sizeof(buf), "%ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
  }
  return buf;
}

ProgressReporter::ProgressReporter(std::string label, std::string unit, std::int64_t total,
                                   double log_interval)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      log_interval_(log_interval),
      tty_(isatty(fileno(stderr)) != 0),
      start_(std::chrono::steady_clock::now()),
      last_print_(start_) {}

double ProgressReporter::elapsed() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void ProgressReporter::Advance(std::int64_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  done_ += n;
  if (quiet_ || finished_) return;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_print_).count();
  // The last line comes from Finish(); a terminal bar is also drawn at 100 %.
  if ((tty_ && (since >= 0.2 || done_ >= total_)) || (!tty_ && since >= log_interval_ && done_ < total_)) {
    last_print_ = now;
    Print(false);
  }
}

void ProgressReporter::Finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (!quiet_) Print(true);
}

void ProgressReporter::Print(bool final_line) {
  const double t = elapsed();
  const double rate = t > 0 ? done_ / t : 0.0;
  const double eta = rate > 0 ? (total_ - done_) / rate : NAN;
  const double fraction = total_ > 0 ? static_cast<double>(done_) / total_ : 1.0;
  if (tty_) {
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(std::lround(kWidth * std::min(1.0, fraction)));
    std::string bar(filled, '#');
    bar.append(kWidth - filled, '.');
    std::fprintf(stderr, "\r%s [%s] %lld/%lld %s  %.2f/s  %s %s   ", label_.c_str(), bar.c_str(),
                 static_cast<long long>(done_), static_cast<long long>(total_), unit_.c_str(), rate,
                 final_line ? "took" : "ETA", FormatDuration(final_line ? t : eta).c_str());
    if (final_line) std::fprintf(stderr, "\n");
  } else {
    std::fprintf(stderr, "%s: %lld/%lld %s (%.0f%%), %.2f %s/s, %s %s\n", label_.c_str(),
                 static_cast<long long>(done_), static_cast<long long>(total_), unit_.c_str(),
                 100 * fraction, rate, unit_.c_str(), final_line ? "took" : "ETA",
                 FormatDuration(final_line ? t : eta).c_str());
  }
  std::fflush(stderr);
}

}  // namespace stride
