#include "progress.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include <unistd.h>

namespace raycast::cli {

ProgressBar::ProgressBar(ProgressMode mode, std::uint64_t total_rays)
    : enabled_(mode == ProgressMode::always || (mode == ProgressMode::automatic && ::isatty(STDERR_FILENO) == 1)),
      wait_a_second_(mode == ProgressMode::automatic),
      total_(std::max<std::uint64_t>(total_rays, 1)),
      start_(std::chrono::steady_clock::now()) {}

ProgressBar::~ProgressBar() {
  if (drawn_) std::fputc('\n', stderr);
}

void ProgressBar::set_done(std::uint64_t rays_done) {
  if (!enabled_) return;
  std::uint64_t previous = done_.load();
  while (previous < rays_done && !done_.compare_exchange_weak(previous, rays_done)) {
  }
  // Whoever finds the bar busy skips this update: drawing never makes a worker wait.
  std::unique_lock lock(drawing_, std::try_to_lock);
  if (!lock.owns_lock()) return;
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  if (wait_a_second_ && seconds < 1) return;
  if (drawn_ && seconds - last_draw_ < 0.1) return;
  draw(done_.load(), seconds);
}

void ProgressBar::finish() {
  if (!enabled_) return;
  std::lock_guard lock(drawing_);
  if (!drawn_ && wait_a_second_) return;  // done within the second: no bar at all
  draw(total_, std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count());
}

void ProgressBar::draw(std::uint64_t done, double seconds) {
  constexpr int bar_width = 30;
  const double fraction = std::min(1.0, static_cast<double>(done) / static_cast<double>(total_));
  const int filled = static_cast<int>(fraction * bar_width);
  const std::string bar = std::string(filled, '#') + std::string(bar_width - filled, '-');
  const double rays_per_second = seconds > 0 ? static_cast<double>(done) / seconds : 0;
  const double left = rays_per_second > 0 ? static_cast<double>(total_ - std::min(done, total_)) / rays_per_second : 0;
  std::fprintf(stderr, "\r[%s] %3d%%  %.2f Mrays/s  %.0f s left ", bar.c_str(), static_cast<int>(fraction * 100),
               rays_per_second / 1e6, std::ceil(left));
  std::fflush(stderr);
  drawn_ = true;
  last_draw_ = seconds;
}

}  // namespace raycast::cli
