#pragma once

// Progress of a long job (STYLE.md: progress and an ETA on a terminal,
// plain periodic log lines otherwise). Thread-safe: workers call Advance().

#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace stride {

class ProgressReporter {
 public:
  /// @param label  what is counted, e.g. "datagen"
  /// @param unit   e.g. "samples"
  /// @param total  the count at completion
  /// @param log_interval  seconds between log lines when stderr is not a terminal
  ProgressReporter(std::string label, std::string unit, std::int64_t total,
                   double log_interval = 5.0);
  /// Counts `n` more done; redraws or logs when due.
  void Advance(std::int64_t n = 1);
  /// Ends the bar (a final line); idempotent.
  void Finish();
  /// Suppresses all output (e.g. with --json or --quiet).
  void set_quiet(bool quiet) { quiet_ = quiet; }

  std::int64_t done() const { return done_; }
  double elapsed() const;

 private:
  void Print(bool final_line);

  std::string label_, unit_;
  std::int64_t total_;
  std::int64_t done_{0};
  double log_interval_;
  bool tty_;
  bool quiet_{false};
  bool finished_{false};
  std::chrono::steady_clock::time_point start_, last_print_;
  std::mutex mutex_;
};

/// "1:02:03", "4:05" or "12 s".
std::string FormatDuration(double seconds);

}  // namespace stride
