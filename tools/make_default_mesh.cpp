// Writes the default scene's mesh: a (2, 3) torus knot tube of 12,800 triangles.

#include <iostream>

#include "raycast/error.h"
#include "raycast/mesh_gen.h"
#include "raycast/mesh_io.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: make_default_mesh OUT.stl\n";
    return 2;
  }
  try {
    raycast::save_stl(raycast::make_torus_knot(2, 3, 1.0, 0.16, 400, 16), argv[1]);
  } catch (const raycast::InputError& error) {
    std::cerr << "make_default_mesh: " << error.what() << '\n';
    return 1;
  }
  return 0;
}
