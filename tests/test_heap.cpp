// The command's heap (app/heap.h): huge pages where they are asked for, and freed memory that
// stays in the heap, whatever its size.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "heap.h"

namespace {

// The VmFlags of the mapping that holds `address`, and whether it is the heap ("" if none).
struct Mapping {
  std::string flags;
  bool heap = false;
  std::uintptr_t bytes = 0;
};
// `address` null: the heap's first mapping.
Mapping mapping_of(const void* address) {
  const auto at = reinterpret_cast<std::uintptr_t>(address);
  std::ifstream smaps("/proc/self/smaps");
  std::string line;
  bool inside = false;
  Mapping found;
  while (std::getline(smaps, line)) {
    std::uintptr_t begin = 0, end = 0;
    char dash = 0;
    std::istringstream head(line);
    if (head >> std::hex >> begin >> dash >> end && dash == '-') {
      const bool heap = line.find("[heap]") != std::string::npos;
      inside = address ? begin <= at && at < end : heap;
      if (inside) {
        found.heap = heap;
        found.bytes = end - begin;
      }
    } else if (inside && line.rfind("VmFlags:", 0) == 0) {
      found.flags = line.substr(8) + " ";
      return found;
    }
  }
  return found;
}

bool advised(const Mapping& m) { return m.flags.find(" hg ") != std::string::npos; }

// prepare_heap with BASRELIEF_HUGEPAGES set to `choice`, then the mapping 48 MiB into a new
// 64 MiB block (past the heap's first 16 MiB, which keep small pages).
Mapping middle_of_a_block_after(const char* choice) {
  ::setenv("BASRELIEF_HUGEPAGES", choice, 1);
  basrelief::cli::prepare_heap();
  char* block = static_cast<char*>(std::malloc(std::size_t{64} << 20));
  if (!block) return {};
  const Mapping middle = mapping_of(block + (std::size_t{48} << 20));
  std::free(block);
  return middle;
}

}  // namespace

TEST(Heap, HugePagesAdviseTheHeapPastItsFirst16MiBAndLargeFreedBlocksStay) {
  if (!basrelief::cli::allocator_is_glibcs()) GTEST_SKIP() << "malloc is not glibc's here";
  const Mapping middle = middle_of_a_block_after("1");
  EXPECT_TRUE(middle.heap);
  EXPECT_TRUE(advised(middle)) << middle.flags;
  // The heap's first pages (where the test's own small blocks live) are not advised.
  const Mapping first = mapping_of(nullptr);
  EXPECT_TRUE(first.heap);
  EXPECT_FALSE(advised(first)) << first.flags;
  EXPECT_GE(first.bytes, std::uintptr_t{16} << 20);
  // Regression: with glibc's limits at INT_MAX, a block of 2 GiB or more was a mapping of its own,
  // and freeing one trimmed the heap, huge-page advice and all. (Address space only: untouched.)
  void* const end = ::sbrk(0);
  char* large = static_cast<char*>(std::malloc(std::size_t{5} << 29));
  ASSERT_NE(large, nullptr);
  EXPECT_TRUE(mapping_of(large).heap);
  std::free(large);
  EXPECT_EQ(::sbrk(0), end);
}

TEST(Heap, HugePagesCanBeTurnedOff) {
  if (!basrelief::cli::allocator_is_glibcs()) GTEST_SKIP() << "malloc is not glibc's here";
  const Mapping middle = middle_of_a_block_after("0");
  EXPECT_TRUE(middle.heap);
  EXPECT_FALSE(advised(middle)) << middle.flags;
}

TEST(Heap, AFaultIsTimed) {
  const double seconds = basrelief::cli::small_page_fault_seconds();
  EXPECT_GT(seconds, 0.0);
  EXPECT_LT(seconds, 0.01);
}
