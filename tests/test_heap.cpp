// The command's heap (app/heap.h): huge pages where they are asked for, and freed memory that
// stays in the heap, whatever its size.
#include <gtest/gtest.h>
#include <sys/mman.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstring>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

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

// prepare_heap with BASRELIEF_HUGEPAGES set to `choice`, then the mapping that holds the first
// byte of the next 1 MiB block, the kind of block a small run allocates first.
Mapping first_block_after(const char* choice) {
  ::setenv("BASRELIEF_HUGEPAGES", choice, 1);
  basrelief::cli::prepare_heap();
  char* block = static_cast<char*>(std::malloc(std::size_t{1} << 20));
  if (!block) return {};
  const Mapping first = mapping_of(block);
  std::free(block);
  return first;
}

}  // namespace

// Regression: the heap's first 16 MiB after the set-up kept 4 KiB pages, and a 64 x 64 relief,
// all of whose 1.7 MB lay there, paid about 300 faults at 11-15 us each.
TEST(Heap, HugePagesAdviseTheHeapFromItsFirstBlockOnAndLargeFreedBlocksStay) {
  if (!basrelief::cli::allocator_is_glibcs()) GTEST_SKIP() << "malloc is not glibc's here";
  const Mapping first_block = first_block_after("1");
  EXPECT_TRUE(first_block.heap);
  EXPECT_TRUE(advised(first_block)) << first_block.flags;
  // The heap's first pages (where the test's own earlier blocks live) are not advised.
  const Mapping start = mapping_of(nullptr);
  EXPECT_TRUE(start.heap);
  EXPECT_FALSE(advised(start)) << start.flags;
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
  // In a fresh process ("threadsafe" runs the test binary again): advice given by an earlier
  // test in this process would stay, in a forked child too.
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(
      {
        const Mapping first_block = first_block_after("0");
        std::_Exit(first_block.heap && !advised(first_block) ? 0 : 1);
      },
      ::testing::ExitedWithCode(0), "");
}

TEST(Heap, AFaultIsTimed) {
  const double seconds = basrelief::cli::small_page_fault_seconds();
  EXPECT_GT(seconds, 0.0);
  EXPECT_LT(seconds, 0.01);
}

// prefault_heap backs the reserve ahead of the run from a thread of its own, and must not change
// a byte: the run writes there meanwhile. A block's first half is rewritten while the thread
// runs, its second half never touched by the test: afterwards the first half holds the last
// pattern, the second half zeros, and every page of it is resident.
TEST(Heap, MemoryTouchedAheadIsBackedAndUnchanged) {
  if (!basrelief::cli::allocator_is_glibcs()) GTEST_SKIP() << "malloc is not glibc's here";
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(
      {
        ::setenv("BASRELIEF_HUGEPAGES", "1", 1);
        basrelief::cli::prepare_heap();
        if (basrelief::cli::heap_reserve_end == 0) std::_Exit(2);
        constexpr std::size_t kHalf = std::size_t{32} << 20;
        auto* block = static_cast<unsigned char*>(std::malloc(2 * kHalf));
        const auto at = reinterpret_cast<std::uintptr_t>(block);
        if (!block || at < basrelief::cli::heap_reserve_begin) std::_Exit(3);
        std::memset(block, 0x5a, kHalf);
        basrelief::cli::prefault_heap(at + 2 * kHalf - basrelief::cli::heap_reserve_begin);
        for (int round = 0; round < 8; ++round)
          std::memset(block, round % 2 ? 0x5a : 0xa5, kHalf);  // ends with 0x5a
        const long page = ::sysconf(_SC_PAGESIZE);
        const auto first = (at + kHalf + page - 1) & ~static_cast<std::uintptr_t>(page - 1);
        const auto last = (at + 2 * kHalf) & ~static_cast<std::uintptr_t>(page - 1);
        std::vector<unsigned char> resident((last - first) / page);
        bool backed = false;
        for (int wait = 0; wait < 2000 && !backed; ++wait) {
          if (::mincore(reinterpret_cast<void*>(first), last - first, resident.data()) != 0)
            std::_Exit(4);
          backed = true;
          for (unsigned char r : resident) backed = backed && (r & 1);
          if (!backed) std::this_thread::sleep_for(std::chrono::milliseconds(10));
        }
        if (!backed) std::_Exit(5);
        for (std::size_t i = 0; i < kHalf; ++i)
          if (block[i] != 0x5a || block[kHalf + i] != 0) std::_Exit(6);
        std::_Exit(0);
      },
      ::testing::ExitedWithCode(0), "");
}
