#pragma once
// The process's heap, set up once by a front end (the library never touches the process). The
// benchmarks' forked children call it too, so that an in-process run costs what the command costs.

#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <limits>

namespace basrelief::cli {

// Page faults are the largest single cost of a million-pixel run on the VMs we measured (a
// third of all cycles; each 4 KiB page costs microseconds there). Two remedies, both for the
// process's heap:
// - keep freed memory in the heap, so a buffer freed and allocated again is not faulted twice;
// - grow the heap once, untouched, and advise the kernel to back it with transparent huge pages
//   (512 times fewer faults). Untouched pages cost no memory. Measured on the 1024 px armadillo
//   at k = 5/9, medians of interleaved runs: see the commit that added it.
// glibc's own switch for this (GLIBC_TUNABLES=glibc.malloc.hugetlb=1) is read only at start-up,
// and re-executing to set it costs a second load of our 140 shared libraries.
inline void prepare_heap() {
  // Blocks up to 2 GiB come from the heap and stay there when freed.
  mallopt(M_MMAP_THRESHOLD, std::numeric_limits<int>::max());
  mallopt(M_TRIM_THRESHOLD, std::numeric_limits<int>::max());
  if (std::getenv("BASRELIEF_NO_HUGEPAGES")) return;
  // 1.5 GiB of address space: what a 2048 x 2048 full-resolution run peaks at.
  constexpr std::size_t kReserve = std::size_t{3} << 29;
  void* block = std::malloc(kReserve);
  if (!block) return;
  const long page = ::sysconf(_SC_PAGESIZE);
  const auto begin =
      (reinterpret_cast<std::uintptr_t>(block) + static_cast<std::uintptr_t>(page) - 1) &
      ~(static_cast<std::uintptr_t>(page) - 1);
  const auto end = (reinterpret_cast<std::uintptr_t>(block) + kReserve) &
                   ~(static_cast<std::uintptr_t>(page) - 1);
  if (end > begin) ::madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
  std::free(block);  // stays in the heap (trim threshold above), advised, for what follows
}

// The studio's heap: a server that runs for hours while sessions of hundreds of megabytes come
// and go must give their memory back. glibc raises its mmap threshold each time a large block is
// freed, after which large arrays come from the heap and fragment it; a fixed threshold keeps
// them in mappings of their own, returned to the system when freed. Fewer arenas (one per
// thread by default, up to 8 per core) leave less memory stranded between them.
inline void prepare_server_heap() {
  mallopt(M_MMAP_THRESHOLD, 256 * 1024);
  mallopt(M_ARENA_MAX, 4);
}

}  // namespace basrelief::cli
