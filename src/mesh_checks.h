#pragma once
// Checks shared by the mesh readers (internal to the library).

#include <string>

#include <Eigen/Core>

namespace raycast::detail {

// Throws InputError when a mesh would have more triangles than allowed or indexable.
void check_triangle_limit(long long count, long long max_triangles, const std::string& file);

// Is the corner finite and within max_coordinate (limits.h)?
bool is_valid_vertex(const Eigen::Vector3d& vertex);

}  // namespace raycast::detail
