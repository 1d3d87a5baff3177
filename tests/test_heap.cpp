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

namespace {
std::size_t resident_bytes() {
  std::ifstream statm("/proc/self/statm");
  std::size_t size = 0, resident = 0;
  statm >> size >> resident;
  return resident * static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
}
}  // namespace

// Before the mesh is written, the heap's free blocks go back to the system (the file's page cache
// takes them): a freed block that prepare_heap keeps in the heap is resident until then.
TEST(Heap, FreeBlocksGoBackBeforeALargeWrite) {
  if (!basrelief::cli::allocator_is_glibcs()) GTEST_SKIP() << "malloc is not glibc's here";
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(
      {
        ::setenv("BASRELIEF_HUGEPAGES", "0", 1);
        basrelief::cli::prepare_heap();
        constexpr std::size_t kBytes = std::size_t{64} << 20;
        char* block = static_cast<char*>(std::malloc(kBytes));
        char* after = static_cast<char*>(std::malloc(4096));  // the block is not the heap's top
        if (!block || !after) std::_Exit(2);
        for (std::size_t i = 0; i < kBytes; i += 4096) block[i] = 1;
        std::free(block);
        const std::size_t kept = resident_bytes();
        basrelief::cli::release_free_heap();
        const std::size_t released = resident_bytes();
        std::free(after);
        std::_Exit(kept > released + (kBytes * 3) / 4 ? 0 : 1);
      },
      ::testing::ExitedWithCode(0), "");
}

// Where faults are slow, a full-resolution run's first touches are made on two threads before it
// starts (fault_in_heap): the pages are resident afterwards, and the run's next large block is
// made of them instead of fresh ones. Where faults are fast, or on one thread, nothing is touched.
TEST(Heap, FaultingInTheHeapLeavesItsNextBlocksResident) {
  if (!basrelief::cli::allocator_is_glibcs()) GTEST_SKIP() << "malloc is not glibc's here";
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  constexpr std::size_t kBytes = std::size_t{128} << 20, kSlack = std::size_t{8} << 20;
  EXPECT_EXIT(
      {
        ::setenv("BASRELIEF_HUGEPAGES", "1", 1);
        basrelief::cli::prepare_heap();
        if (!basrelief::cli::heap_faults_are_slow) std::_Exit(2);
        const std::size_t before = resident_bytes();
        basrelief::cli::fault_in_heap(kBytes, 2);
        const std::size_t faulted = resident_bytes();
        if (faulted < before + kBytes - kSlack) std::_Exit(3);
        char* block = static_cast<char*>(std::malloc(kBytes / 2));
        if (!block) std::_Exit(4);
        for (std::size_t i = 0; i < kBytes / 2; i += 4096) block[i] = 1;
        const std::size_t used = resident_bytes();
        std::free(block);
        std::_Exit(used < faulted + kSlack ? 0 : 5);
      },
      ::testing::ExitedWithCode(0), "");
  for (const char* choice : {"0", "1"})
    EXPECT_EXIT(
        {
          ::setenv("BASRELIEF_HUGEPAGES", choice, 1);
          basrelief::cli::prepare_heap();
          const std::size_t before = resident_bytes();
          // Fast faults: nothing to gain; slow ones on one thread: the run touches them as fast.
          basrelief::cli::fault_in_heap(kBytes, choice[0] == '0' ? 2 : 1);
          std::_Exit(resident_bytes() < before + kSlack ? 0 : 1);
        },
        ::testing::ExitedWithCode(0), "")
        << "BASRELIEF_HUGEPAGES=" << choice;
}
