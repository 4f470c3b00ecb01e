// The arrays that the walks read (WalkedArrayAllocator, detail::WalkedArrayStorage): below
// 4 MiB from the heap, from there on 2 MiB-aligned mappings of their own with huge pages
// asked for.

#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <string>
#include <vector>

#include "raycast/bvh.h"
#include "raycast/mesh_gen.h"

namespace raycast {
namespace {

constexpr std::uintptr_t two_mib = std::uintptr_t{2} << 20;

// The VmFlags of the mapping that holds address (from /proc/self/smaps), or "" if none does.
std::string mapping_flags(const void* address) {
  const auto target = reinterpret_cast<std::uintptr_t>(address);
  std::ifstream smaps("/proc/self/smaps");
  std::string line;
  bool inside = false;
  while (std::getline(smaps, line)) {
    std::uintptr_t low = 0, high = 0;
    if (std::sscanf(line.c_str(), "%lx-%lx", &low, &high) == 2) {  // a mapping's first line
      inside = target >= low && target < high;
    } else if (inside && line.rfind("VmFlags:", 0) == 0) {
      return line.substr(8) + " ";
    }
  }
  return "";
}

TEST(BvhMemory, BigWalkedArraysHaveHugePagesAskedForAndSmallOnesComeFromTheHeap) {
  if (!std::ifstream("/proc/self/smaps")) GTEST_SKIP() << "/proc/self/smaps is not readable here";
  // Big: 2 MiB-aligned, the advice given ("hg" in VmFlags), every element writable and kept.
  std::vector<std::uint64_t, WalkedArrayAllocator<std::uint64_t>> big(3 * (detail::huge_page_array_bytes / 8) + 5);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(big.data()) % two_mib, 0u);
  std::iota(big.begin(), big.end(), std::uint64_t{7});
  EXPECT_NE(mapping_flags(big.data()).find(" hg "), std::string::npos) << mapping_flags(big.data());
  EXPECT_EQ(big.back(), 7 + big.size() - 1);
  // Growing past the threshold moves the contents into such a mapping.
  std::vector<std::uint64_t, WalkedArrayAllocator<std::uint64_t>> grown;
  for (std::uint64_t k = 0; k < detail::huge_page_array_bytes / 8 * 2; ++k) grown.push_back(k * 3);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(grown.data()) % two_mib, 0u);
  for (std::size_t k = 0; k < grown.size(); k += 4099) ASSERT_EQ(grown[k], 3 * k);
  // Small: the heap, no advice.
  std::vector<std::uint64_t, WalkedArrayAllocator<std::uint64_t>> small(detail::huge_page_array_bytes / 8 - 1, 1);
  EXPECT_EQ(mapping_flags(small.data()).find(" hg "), std::string::npos);
  // A big tree's packets are such an array (and its nodes, once they reach 4 MiB).
  Scene scene;
  scene.objects.push_back(make_icosphere({0, 0, 0}, 1, 6));
  const SceneBvh bvh = build_scene_bvh(scene);
  ASSERT_GE(bvh.packets.size() * sizeof(BvhPacket), detail::huge_page_array_bytes);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(bvh.packets.data()) % two_mib, 0u);
  EXPECT_NE(mapping_flags(bvh.packets.data()).find(" hg "), std::string::npos);
}

}  // namespace
}  // namespace raycast
