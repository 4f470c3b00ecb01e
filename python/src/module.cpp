// raycast._core: the C++ library for Python. The public API is the package
// raycast (python/raycast/), which shapes the arguments and calls this module.

#include <nanobind/nanobind.h>

#include "bindings.h"
#include "raycast/error.h"
#include "raycast/version.h"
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

  raycast_python::bind_camera(m);
  raycast_python::bind_scene(m);
  raycast_python::bind_views(m);
}
