#pragma once
// The process's heap, set up once by a front end (the library never touches the process). The
// benchmarks' forked children call it too, so that an in-process run costs what the command costs.

#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>

#if __has_include(<valgrind/valgrind.h>)
#include <valgrind/valgrind.h>
#endif

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <string_view>

namespace basrelief::cli {

// The first touch of a fresh 4 KiB page, in seconds: the median of 16 pages (about 0.2 ms where a
// fault costs 12 us, 10 us where it costs 0.5).
inline double small_page_fault_seconds() {
  constexpr int kPages = 16;
  const long page = ::sysconf(_SC_PAGESIZE);
  void* block = ::mmap(nullptr, kPages * static_cast<std::size_t>(page), PROT_READ | PROT_WRITE,
                       MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (block == MAP_FAILED) return 0;
  std::array<double, kPages> seconds{};
  for (int i = 0; i < kPages; ++i) {
    volatile char* at = static_cast<char*>(block) + static_cast<std::size_t>(i) * page;
    const auto start = std::chrono::steady_clock::now();
    *at = 1;
    seconds[i] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  ::munmap(block, kPages * static_cast<std::size_t>(page));
  std::nth_element(seconds.begin(), seconds.begin() + kPages / 2, seconds.end());
  return seconds[kPages / 2];
}

// False under AddressSanitizer or valgrind, whose allocators replace glibc's: mallopt does
// nothing there, and the reserve below would be a real 8 GiB block (ASan writes 1 GiB of shadow
// when it is freed).
inline bool allocator_is_glibcs() {
#if defined(__SANITIZE_ADDRESS__)
  return false;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
  return false;
#endif
#endif
#ifdef RUNNING_ON_VALGRIND
  if (RUNNING_ON_VALGRIND) return false;
#endif
  return true;
}

// Page faults are a large cost of a million-pixel run on the VMs we measured. Two remedies for
// the process's heap:
// - keep freed memory in the heap, so a buffer freed and allocated again is not faulted twice
//   (always on);
// - grow the heap once, untouched, and advise the kernel to back it with transparent huge pages
//   (512 times fewer faults), when a 4 KiB fault is slow: on by the measure below, forced with
//   BASRELIEF_HUGEPAGES=1 or =0. Outputs do not depend on it, only the time does.
// The two kinds of VM we have run on want opposite choices:
// - Where a 4 KiB fault costs 11-15 us (Firecracker with PVM, 2026-12-14, session 8), huge pages
//   halve large runs, cold (6 s idle before each) as well as back to back: the 1024 px armadillo
//   full-resolution 0.53-0.98 s -> 0.29-0.44 s, the 4096 px one 9.6-12.2 s -> 6.2-7.4 s (3 cold
//   runs each); a 64 x 64 relief 20.5-23.1 ms -> 17.0-21.9 ms (back to back, 2026-12-14,
//   session 9), once its first blocks got huge pages too (prepare_heap); `--version` the same.
//   The first touch of a huge page costs 0.13 ms here, and 2.6-3.5 ms one time in three or
//   four; 512 first touches of 4 KiB pages cost 5.8 ms.
// - Where a 4 KiB fault costs about 0.4 us (65 ms for 150 MB), the balloon driver reports free
//   2 MiB blocks to the host, and the first touch of a reported block waits for the host (about
//   6 ms per huge page: 0.9 s for 150 MB). Memory freed less than about 2 s earlier is not
//   reported yet, so huge pages won in back-to-back runs and lost in one run in two otherwise;
//   4 KiB pages come from smaller free fragments, which the driver does not report. Measured with
//   the 1024 px armadillo, 5 interleaved runs a mode (2026-12-14): with huge pages 0.36-1.04 s
//   full, 0.66-1.49 s adaptive; without, 0.42-0.50 s and 0.69-0.74 s.
// 3 us a fault lies between the two (and above bare metal's fraction of a microsecond).
inline bool huge_pages_pay() {
  if (!allocator_is_glibcs()) return false;
  if (const char* forced = std::getenv("BASRELIEF_HUGEPAGES"))
    return std::string_view(forced) == "1";
  return small_page_fault_seconds() > 3e-6;
}

// prepare_heap's never-touched block below the first huge page (a variable, so that the compiler
// does not elide a block nothing reads).
inline void* heap_padding = nullptr;
// Whether prepare_heap advised huge pages, i.e. found a fault slow.
inline bool heap_faults_are_slow = false;

inline void prepare_heap() {
  // Every block comes from the heap and stays there when freed (-1: no limit; INT_MAX would send
  // blocks of 2 GiB or more to mappings of their own, and trim a free top that large).
  mallopt(M_MMAP_THRESHOLD, -1);
  mallopt(M_TRIM_THRESHOLD, -1);
  if (!huge_pages_pay()) return;
  // Address space only, until touched: half the memory, up to 8 GiB (an 8192 px error-mode run
  // peaks at 6 GB); where the system refuses that much, no huge pages.
  const long page = ::sysconf(_SC_PAGESIZE);
  const std::size_t memory = static_cast<std::size_t>(std::max(0L, ::sysconf(_SC_PHYS_PAGES))) *
                             static_cast<std::size_t>(page);
  const std::size_t reserve = std::min(memory / 2, std::size_t{8} << 30);
  constexpr std::uintptr_t kHugePage = std::uintptr_t{2} << 20;
  if (reserve <= 8 * kHugePage) return;
  void* block = std::malloc(reserve);
  if (!block) return;
  // The kernel backs with a huge page only a whole aligned 2 MiB of which nothing is touched yet,
  // so what follows should start on such a boundary: a never-touched block (kept for the life of
  // the process) fills the heap up to it. Without it, the first 0-2 MiB of what follows (the heap's
  // start is random) would take 4 KiB faults: all of a 64 x 64 relief's 1.7 MB in most runs,
  // about 300 faults at 11-15 us.
  // glibc's chunk of a request n is (n + 23) rounded down to 16 bytes, after a 16-byte header, so
  // a request of gap - 16 ends exactly on the boundary.
  const auto at = reinterpret_cast<std::uintptr_t>(block);
  std::uintptr_t boundary = (at + kHugePage - 1) & ~(kHugePage - 1);
  if (boundary - at < 32) boundary += kHugePage;
  std::free(block);
  heap_padding = std::malloc(boundary - at - 16);
  block = std::malloc(reserve);
  if (!block) return;
  // Advise from the block's first page in case the padding came from elsewhere (a free block of
  // that size): then only the advice's first 2 MiB lose huge pages.
  const auto mask = ~(static_cast<std::uintptr_t>(page) - 1);
  const auto begin = (reinterpret_cast<std::uintptr_t>(block) + page - 1) & mask;
  const auto end = (reinterpret_cast<std::uintptr_t>(block) + reserve) & mask;
  ::madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
  heap_faults_are_slow = true;
  std::free(block);  // stays in the heap (no trimming), advised, for what follows
}

// Once the relief is made, before its files are written: the heap's free blocks go back to the
// system. prepare_heap keeps freed memory for the run's own reuse, but nothing reuses it after the
// solve, and a large mesh's page cache (1.4 GB for a 4096 px full-resolution STL) would otherwise
// take fresh pages, whose first touch is what the heap's set-up avoids elsewhere. With the STL
// writer's overlap and the heights dropped (relief_command.cpp), in rounds like bench_scale's
// (FFT, adaptive, full, error; 6 a build, 2026-12-14): the 4096 px full run's median
// 4.01 -> 3.70 s. Alone, in 5 such rounds, it was no faster (4.13 -> 4.42 s): the measure is
// noisy at that level, and its benefit depends on what the run before left free.
inline void release_free_heap() {
  if (allocator_is_glibcs()) ::malloc_trim(0);
}

// Faults in the heap's next `bytes` (a block from its top, freed again: it stays in the heap) on
// `threads` threads at once, where prepare_heap found faults slow, for a run that is known to
// touch that much. On such a VM the host backs each fresh page at its first touch, and two cores
// do that in about half the time of one (814 MB: 0.58-0.81 s on two threads, 1.25 s on one,
// 2026-12-14), while the stages that allocate touch their memory from one thread, mostly (a
// vector's zeroing, the Galerkin product's arrays, the CG's vectors). Touching more than the run
// uses would only add to its peak, so the caller asks for a lower bound.
inline void fault_in_heap(std::size_t bytes, int threads) {
  constexpr std::size_t kPage = 4096, kWorthFrom = std::size_t{64} << 20;
  if (!heap_faults_are_slow || threads < 2 || bytes < kWorthFrom) return;
  auto* block = static_cast<volatile unsigned char*>(std::malloc(bytes));
  if (!block) return;
  const std::size_t pages = bytes / kPage;
  // The run's own OpenMP threads: a thread started for it got a heap arena of its own, after
  // which the 2048 px full grid peaked at 457 MB instead of 301 (the mesh's arrays no longer went
  // where the solve's had been), and the 8192 px one at 5.7 GB instead of 4.4.
#if defined(_OPENMP)
#pragma omp parallel for schedule(static) num_threads(threads)
#endif
  for (std::size_t page = 0; page < pages; ++page) block[page * kPage] = 0;
  std::free(const_cast<unsigned char*>(block));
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
