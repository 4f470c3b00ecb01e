#pragma once
// How every query of the Python module runs: without the GIL, on the chosen number
// of threads, and stoppable with Ctrl-C.

#include <functional>

#include "raycast/ray_batch.h"

namespace raycast_python {

// The thread count of calls that name none; 0 means every core.
int default_threads();
void set_default_threads(int threads);

// Runs work(cancel) with the GIL released in a oneTBB arena of `threads` threads (0:
// the default). Large work runs on a helper thread while this one polls Python's
// signal handlers: on Ctrl-C it sets the cancel flag, waits for the work to stop and
// raises KeyboardInterrupt, so a long call ends within milliseconds and leaves the
// process usable. Exceptions of the work reach the caller.
void run_query(int threads, bool large, const std::function<void(const raycast::CancelFlag*)>& work);

}  // namespace raycast_python
