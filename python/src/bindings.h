#pragma once
// The parts of the raycast._core module, each bound in its own file.

#include <nanobind/nanobind.h>

namespace raycast_python {

void bind_camera(nanobind::module_& m);
void bind_scene(nanobind::module_& m);
void bind_views(nanobind::module_& m);

}  // namespace raycast_python
