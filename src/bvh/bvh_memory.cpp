// Storage for the arrays that the walks read (WalkedArrayAllocator, bvh.h): huge pages for the big ones.

#include <sys/mman.h>
#include <unistd.h>

#include <cstdint>
#include <new>

#include "raycast/bvh.h"

namespace raycast::detail {

namespace {

constexpr std::uintptr_t huge_page_bytes = std::uintptr_t{2} << 20;

// The array's bytes rounded up to whole pages: the length of its mapping.
std::size_t whole_pages(std::size_t bytes) {
  static const auto page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
  return (bytes + page - 1) / page * page;
}

bool mapped_on_its_own(std::size_t bytes, std::size_t alignment) {
  return bytes >= huge_page_array_bytes && alignment <= huge_page_bytes;
}

}  // namespace

void* WalkedArrayStorage::allocate(std::size_t bytes, std::size_t alignment) {
  if (!mapped_on_its_own(bytes, alignment)) return ::operator new(bytes, std::align_val_t{alignment});
  // A mapping of its own, given back whole when the array is freed (rather than left in
  // the heap): one huge page more than it needs, then the parts before the first
  // 2 MiB boundary and after the array's last page unmapped again.
  const std::size_t length = whole_pages(bytes);
  void* mapping = mmap(nullptr, length + huge_page_bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (mapping == MAP_FAILED) throw std::bad_alloc();
  const auto first = reinterpret_cast<std::uintptr_t>(mapping);
  const std::uintptr_t start = (first + huge_page_bytes - 1) / huge_page_bytes * huge_page_bytes;
  const std::uintptr_t head = start - first;  // below a huge page: mmap's addresses are page-aligned
  if (head > 0) munmap(mapping, head);
  munmap(reinterpret_cast<void*>(start + length), huge_page_bytes - head);
  void* storage = reinterpret_cast<void*>(start);
#ifdef MADV_HUGEPAGE
  // Advice only, over the whole huge pages (the last partial one keeps 4 KiB pages, so that
  // no memory past the array becomes resident): where the kernel has none to give, the
  // array gets 4 KiB pages as any other.
  madvise(storage, length / huge_page_bytes * huge_page_bytes, MADV_HUGEPAGE);
#endif
  return storage;
}

void WalkedArrayStorage::free(void* storage, std::size_t bytes, std::size_t alignment) noexcept {
  if (!mapped_on_its_own(bytes, alignment)) return ::operator delete(storage, std::align_val_t{alignment});
  munmap(storage, whole_pages(bytes));
}

}  // namespace raycast::detail
