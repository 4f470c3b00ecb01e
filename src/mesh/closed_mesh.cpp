// Whether a mesh is closed (is_closed), by vertex index, in linear time: the
// directed edges grouped by their first vertex (counting sort), then each edge
// looked up, and its reverse, in the short lists of its two vertices.

#include <cstdint>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include "raycast/ray_queries.h"

namespace raycast {

bool is_closed(const Mesh& mesh) {
  const std::size_t vertex_count = mesh.vertices.size();
  for (const auto& corner : mesh.triangles) {
    for (const std::int32_t index : corner)
      if (index < 0 || static_cast<std::size_t>(index) >= vertex_count) return false;
    if (corner[0] == corner[1] || corner[1] == corner[2] || corner[2] == corner[0]) return false;
  }

  // targets[first[v] .. first[v + 1] - 1]: the ends of the directed edges leaving v.
  std::vector<std::size_t> first(vertex_count + 1, 0);
  for (const auto& corner : mesh.triangles)
    for (const std::int32_t index : corner) ++first[static_cast<std::size_t>(index) + 1];
  for (std::size_t v = 0; v < vertex_count; ++v) first[v + 1] += first[v];
  std::vector<std::int32_t> targets(first[vertex_count]);
  {
    std::vector<std::size_t> next(first.begin(), first.end() - 1);
    for (const auto& corner : mesh.triangles)
      for (int k = 0; k < 3; ++k) targets[next[corner[k]]++] = corner[(k + 1) % 3];
  }
  const auto uses = [&](std::int32_t from, std::int32_t to) {
    int n = 0;
    for (std::size_t e = first[from]; e < first[from + 1]; ++e) n += targets[e] == to;
    return n;
  };

  // Closed when every directed edge occurs once and its reverse once.
  return tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, vertex_count, 4096), true,
      [&](const tbb::blocked_range<std::size_t>& range, bool closed) {
        for (std::size_t v = range.begin(); closed && v != range.end(); ++v) {
          const auto from = static_cast<std::int32_t>(v);
          for (std::size_t e = first[v]; closed && e < first[v + 1]; ++e)
            closed = uses(from, targets[e]) == 1 && uses(targets[e], from) == 1;
        }
        return closed;
      },
      [](bool x, bool y) { return x && y; });
}

}  // namespace raycast
