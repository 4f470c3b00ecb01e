#pragma once
// How the benchmark measures: wall-clock times, medians of rounds run side by side,
// and the process's peak resident memory.

#include <chrono>
#include <functional>
#include <vector>

namespace raycast::bench {

using Clock = std::chrono::steady_clock;

// Milliseconds since start.
double milliseconds_since(Clock::time_point start);

// Milliseconds f takes, once.
double time_ms(const std::function<void()>& f);

// The median of some timings.
double median(std::vector<double> times);

// Median times of several runs measured side by side: one untimed warm-up run each,
// then `rounds` rounds in which every run goes once, so that the machine's drifts
// (frequency, other load) fall on all of them alike.
std::vector<double> interleaved_medians_ms(int rounds, const std::vector<std::function<void()>>& runs);

// Resets the kernel's peak-resident counter (VmHWM), after handing memory freed
// before back to the system, so that what follows is measured alone.
void reset_peak_memory();

// Peak resident memory since the last reset, in bytes.
double peak_memory_bytes();

}  // namespace raycast::bench
