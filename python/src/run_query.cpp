#include "run_query.h"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <thread>

#include <nanobind/nanobind.h>
#include <tbb/task_arena.h>

namespace nb = nanobind;

namespace raycast_python {

namespace {

std::atomic<int> global_threads{0};

}  // namespace

int default_threads() { return global_threads.load(); }

void set_default_threads(int threads) {
  if (threads < 0) throw std::invalid_argument("threads: must be 0 (every core) or positive, got " + std::to_string(threads));
  global_threads = threads;
}

void run_query(int threads, bool large, const std::function<void(const raycast::CancelFlag*)>& work) {
  if (threads < 0) throw std::invalid_argument("threads: must be 0 (every core) or positive, got " + std::to_string(threads));
  if (threads == 0) threads = default_threads();
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);

  if (!large) {
    // Too short to be worth a helper thread: Ctrl-C is seen when it returns.
    nb::gil_scoped_release release;
    arena.execute([&] { work(nullptr); });
    return;
  }

  raycast::CancelFlag cancel{false};
  std::exception_ptr error;
  std::mutex mutex;
  std::condition_variable finished;
  bool done = false;
  bool interrupted = false;
  {
    nb::gil_scoped_release release;
    std::thread worker([&] {
      try {
        arena.execute([&] { work(&cancel); });
      } catch (...) {
        error = std::current_exception();
      }
      std::lock_guard lock(mutex);
      done = true;
      finished.notify_one();
    });
    std::unique_lock lock(mutex);
    while (!finished.wait_for(lock, std::chrono::milliseconds(50), [&] { return done; })) {
      if (interrupted) continue;
      lock.unlock();
      {
        nb::gil_scoped_acquire acquire;
        // A pending KeyboardInterrupt stays set as this thread's Python error.
        if (PyErr_CheckSignals() != 0) interrupted = true;
      }
      if (interrupted) cancel = true;
      lock.lock();
    }
    lock.unlock();
    worker.join();
  }
  if (interrupted) throw nb::python_error();
  if (error) std::rethrow_exception(error);
}

}  // namespace raycast_python
