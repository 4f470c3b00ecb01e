#include "output_cache.h"

#include <sys/mman.h>

#include <cstdlib>
#include <deque>
#include <mutex>
#include <new>
#include <unordered_map>

namespace raycast_python {

namespace {

// Outputs below this come from malloc, which reuses small blocks by itself.
constexpr std::size_t big_output = std::size_t{1} << 20;
constexpr std::size_t block_unit = std::size_t{1} << 16;

struct OutputCache {
  std::mutex mutex;
  std::size_t limit = std::size_t{256} << 20;  // two sets of outputs of 2 M rays (112 MB each)
  struct Block {
    void* data;
    std::size_t size;
  };
  std::unordered_map<void*, std::size_t> mapped;  // every live or cached block, by address: its size
  std::deque<Block> free_blocks;                  // cached blocks, oldest first
  std::size_t free_bytes = 0;

  // Drops cached blocks, oldest first, until at most `room` bytes are cached. Holds mutex.
  void trim(std::size_t room) {
    while (free_bytes > room && !free_blocks.empty()) {
      const Block block = free_blocks.front();
      free_blocks.pop_front();
      free_bytes -= block.size;
      mapped.erase(block.data);
      munmap(block.data, block.size);
    }
  }
};

OutputCache& cache() {
  static OutputCache* instance = new OutputCache;  // never destroyed: arrays may outlive static destruction
  return *instance;
}

}  // namespace

void* allocate_output(std::size_t bytes) {
  if (bytes < big_output) {
    void* data = std::malloc(bytes > 0 ? bytes : 1);
    if (data == nullptr) throw std::bad_alloc();
    return data;
  }
  const std::size_t size = (bytes + block_unit - 1) / block_unit * block_unit;
  OutputCache& c = cache();
  std::lock_guard lock(c.mutex);
  // The smallest cached block that fits with at most a quarter to spare: a loop asks for
  // the same shapes again.
  auto fit = c.free_blocks.end();
  for (auto it = c.free_blocks.begin(); it != c.free_blocks.end(); ++it)
    if (it->size >= size && it->size <= size + size / 4 && (fit == c.free_blocks.end() || it->size < fit->size)) fit = it;
  if (fit != c.free_blocks.end()) {
    void* block = fit->data;
    c.free_bytes -= fit->size;
    c.free_blocks.erase(fit);
    return block;
  }
  // None fits: at least as many cached bytes as this takes go back first (oldest
  // first), so a miss never grows the process while the cache holds that much.
  c.trim(c.free_bytes > size ? c.free_bytes - size : 0);
  void* block = mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (block == MAP_FAILED) throw std::bad_alloc();
  c.mapped.emplace(block, size);
  return block;
}

void release_output(void* data) noexcept {
  OutputCache& c = cache();
  std::lock_guard lock(c.mutex);
  const auto found = c.mapped.find(data);
  if (found == c.mapped.end()) {
    std::free(data);  // a small output from malloc
    return;
  }
  const std::size_t size = found->second;
  if (size > c.limit) {
    c.mapped.erase(found);
    munmap(data, size);
    return;
  }
  c.trim(c.limit - size);
  c.free_blocks.push_back({data, size});
  c.free_bytes += size;
}

void set_output_cache_limit(std::size_t bytes) {
  OutputCache& c = cache();
  std::lock_guard lock(c.mutex);
  c.limit = bytes;
  c.trim(bytes);
}

std::size_t output_cache_limit() {
  OutputCache& c = cache();
  std::lock_guard lock(c.mutex);
  return c.limit;
}

std::size_t output_cache_bytes() {
  OutputCache& c = cache();
  std::lock_guard lock(c.mutex);
  return c.free_bytes;
}

}  // namespace raycast_python
