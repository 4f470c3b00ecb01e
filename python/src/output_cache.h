#pragma once
// Where the bindings' big output arrays come from: fresh pages, or blocks that
// earlier outputs gave back. On this kind of machine the kernel takes about 0.5 ms to
// fault in each fresh megabyte, more than casting a million rays into a simple scene
// takes, and a caller that casts in a loop frees the last outputs before it asks for
// new ones. So a few freed blocks are kept, up to a byte limit, for the next call
// (Dr.Jit, under Mitsuba, caches its allocations the same way).

#include <cstddef>

namespace raycast_python {

// Storage for `bytes` of output, released with release_output: a cached block of at
// least that size and at most a quarter more, or else fresh memory, for which at least
// as many cached bytes are released first (oldest first). Throws std::bad_alloc.
void* allocate_output(std::size_t bytes);

// Gives storage from allocate_output back: kept for reuse while the cache has room, else returned to the system.
void release_output(void* data) noexcept;

// The most bytes of freed outputs kept for reuse (0 keeps none); the default is 256 MiB.
void set_output_cache_limit(std::size_t bytes);
std::size_t output_cache_limit();

// The bytes held for reuse now.
std::size_t output_cache_bytes();

}  // namespace raycast_python
