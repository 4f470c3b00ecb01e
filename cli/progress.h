#pragma once
// The progress bar of long renders, on stderr: fraction done, rays per second, time left.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>

namespace raycast::cli {

// When the bar is drawn.
enum class ProgressMode {
  automatic,  // on a terminal only, once the work has taken a second
  always,     // --progress: from the start, even into a pipe or a log
  never,      // --quiet
};

// Counts rays done out of a total and redraws one line on stderr at most ten times a
// second. advance() may be called from any thread.
class ProgressBar {
 public:
  ProgressBar(ProgressMode mode, std::uint64_t total_rays);
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;
  // Ends the line if a bar was drawn.
  ~ProgressBar();

  // Sets the rays done so far (it only grows).
  void set_done(std::uint64_t rays_done);

  // Draws the final state (100%) if a bar is being drawn.
  void finish();

 private:
  void draw(std::uint64_t done, double seconds);

  bool enabled_;
  bool wait_a_second_;
  std::uint64_t total_;
  std::chrono::steady_clock::time_point start_;
  std::atomic<std::uint64_t> done_ = 0;
  std::mutex drawing_;
  double last_draw_ = -1;
  bool drawn_ = false;
};

}  // namespace raycast::cli
