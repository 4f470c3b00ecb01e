// raycast._core: the C++ library for Python. The public API is the package
// raycast (python/raycast/), which shapes the arguments and calls this module.

#include <nanobind/nanobind.h>

#include "bindings.h"
#include "raycast/error.h"
#include "raycast/version.h"
#include "output_cache.h"
#include "run_query.h"

namespace nb = nanobind;
using namespace nb::literals;

NB_MODULE(_core, m) {
  m.doc() = "The C++ core of raycast (use the raycast package, not this module).";
  m.attr("__version__") = raycast::version;

  // Bad scene and mesh files: the command's "FILE: FIELD: PROBLEM" message, as a ValueError.
  nb::exception<raycast::InputError>(m, "InputError", PyExc_ValueError);

  m.def("set_threads", &raycast_python::set_default_threads, "threads"_a,
        "Sets the number of threads of calls that name none (0: every core).");
  m.def("get_threads", &raycast_python::default_threads,
        "The number of threads of calls that name none (0: every core).");

  m.def("set_output_cache_limit", &raycast_python::set_output_cache_limit, "bytes"_a,
        "Sets how many bytes of freed output arrays are kept for the next calls to reuse "
        "(default 256 MiB; 0 keeps none). Fresh pages cost the kernel about 0.5 ms per megabyte "
        "to fault in, more than casting a million rays into a simple scene.");
  m.def("get_output_cache_limit", &raycast_python::output_cache_limit,
        "The most bytes of freed output arrays kept for reuse (see set_output_cache_limit).");
  m.def("output_cache_bytes", &raycast_python::output_cache_bytes,
        "The bytes of freed output arrays held for reuse now.");

  raycast_python::bind_camera(m);
  raycast_python::bind_scene(m);
  raycast_python::bind_views(m);
}
