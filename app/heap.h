#pragma once
// The process's heap, set up once by a front end (the library never touches the process). The
// benchmarks' forked children call it too, so that an in-process run costs what the command costs.

#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <limits>
#include <string_view>

namespace basrelief::cli {

// Page faults are a large cost of a million-pixel run on the VMs we measured. Two remedies for
// the process's heap:
// - keep freed memory in the heap, so a buffer freed and allocated again is not faulted twice
//   (always on);
// - grow the heap once, untouched, and advise the kernel to back it with transparent huge pages
//   (512 times fewer faults). Off unless BASRELIEF_HUGEPAGES=1: on the Firecracker VMs we run on,
//   the balloon driver reports free 2 MiB blocks to the host, and the first touch of a reported
//   block waits for the host (about 6 ms per huge page: 0.9 s for 150 MB, against 65 ms with
//   4 KiB faults). Memory freed less than about 2 s earlier is not reported yet, so huge pages
//   won in back-to-back runs and lost in one run in two otherwise; 4 KiB pages come from smaller
//   free fragments, which the driver does not report. Measured with the 1024 px armadillo, 5
//   interleaved runs a mode (2026-12-14): with huge pages 0.36-1.04 s full, 0.66-1.49 s adaptive;
//   without, 0.42-0.50 s and 0.69-0.74 s.
inline void prepare_heap() {
  // Blocks up to 2 GiB come from the heap and stay there when freed.
  mallopt(M_MMAP_THRESHOLD, std::numeric_limits<int>::max());
  mallopt(M_TRIM_THRESHOLD, std::numeric_limits<int>::max());
  const char* huge_pages = std::getenv("BASRELIEF_HUGEPAGES");
  if (!huge_pages || std::string_view(huge_pages) != "1") return;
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
