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
};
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
      inside = begin <= at && at < end;
      if (inside) found.heap = line.find("[heap]") != std::string::npos;
    } else if (inside && line.rfind("VmFlags:", 0) == 0) {
      found.flags = line.substr(8) + " ";
      return found;
    }
  }
  return found;
}

bool advised(const Mapping& m) { return m.flags.find(" hg ") != std::string::npos; }

}  // namespace

TEST(Heap, HugePagesAdviseTheHeapPastItsFirst16MiBAndLargeFreedBlocksStay) {
  if (!basrelief::cli::allocator_is_glibcs()) GTEST_SKIP() << "malloc is not glibc's here";
  ::setenv("BASRELIEF_HUGEPAGES", "1", 1);
  basrelief::cli::prepare_heap();
  char* block = static_cast<char*>(std::malloc(std::size_t{64} << 20));
  ASSERT_NE(block, nullptr);
  const Mapping middle = mapping_of(block + (std::size_t{48} << 20));
  EXPECT_TRUE(middle.heap);
  EXPECT_TRUE(advised(middle)) << middle.flags;
  // The heap's first pages (where the test's own small blocks live) are not advised.
  void* small = std::malloc(64);
  EXPECT_FALSE(advised(mapping_of(small))) << mapping_of(small).flags;
  std::free(small);
  std::free(block);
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
  ::setenv("BASRELIEF_HUGEPAGES", "0", 1);
  basrelief::cli::prepare_heap();
  char* block = static_cast<char*>(std::malloc(std::size_t{64} << 20));
  ASSERT_NE(block, nullptr);
  const Mapping middle = mapping_of(block + (std::size_t{48} << 20));
  EXPECT_TRUE(middle.heap);
  EXPECT_FALSE(advised(middle)) << middle.flags;
  std::free(block);
}

TEST(Heap, AFaultIsTimed) {
  const double seconds = basrelief::cli::small_page_fault_seconds();
  EXPECT_GT(seconds, 0.0);
  EXPECT_LT(seconds, 0.01);
}
