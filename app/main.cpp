// The basrelief command line: one subcommand a file (relief_command.cpp, render_command.cpp),
// each options in, one library call, files out. Here: the heap, the parser, and the one place
// where errors become a line on stderr and an exit code: 0 done, 2 bad input or unwritable
// output, 3 the solver failed, 1 anything unexpected.

#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <vector>

#include "basrelief/types.h"
#include "cli.h"

namespace br = basrelief;
namespace cli = basrelief::cli;

// Page faults are the largest single cost of a million-pixel run on the VMs we measured (a
// third of all cycles; each 4 KiB page costs microseconds there). Two remedies, both for the
// process's heap:
// - keep freed memory in the heap, so a buffer freed and allocated again is not faulted twice;
// - grow the heap once, untouched, and advise the kernel to back it with transparent huge pages
//   (512 times fewer faults). Untouched pages cost no memory. Measured on the 1024 px armadillo
//   at k = 5/9, medians of interleaved runs: see the commit that added it.
// glibc's own switch for this (GLIBC_TUNABLES=glibc.malloc.hugetlb=1) is read only at start-up,
// and re-executing to set it costs a second load of our 140 shared libraries.
void prepare_heap() {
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

int main(int argc, char** argv) {
  prepare_heap();
  CLI::App app{"basrelief: bas-relief meshes from normal images"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "basrelief 0.1.0");

  const std::vector<cli::Command> commands = {
      cli::add_relief_command(app), cli::add_render_command(app), cli::add_preview_command(app),
      cli::add_compare_command(app)};

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "basrelief: %s (see basrelief relief --help)\n", e.what());
    return 2;
  }

  try {
    for (const cli::Command& command : commands)
      if (command.app->parsed()) return command.run();
  } catch (const br::SolverError& e) {
    std::fprintf(stderr, "basrelief: solver failed: %s\n", e.what());
    return 3;
  } catch (const br::InvalidInputError& e) {
    const std::string flag = cli::flag_of(e.parameter());
    std::fprintf(stderr, "basrelief: %s%s\n", e.what(),
                 flag.empty() ? "" : (" (" + flag + ")").c_str());
    return 2;
  } catch (const br::Error& e) {
    std::fprintf(stderr, "basrelief: %s\n", e.what());
    return 2;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "basrelief: out of memory (try a smaller image)\n");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "basrelief: internal error: %s\n", e.what());
    return 1;
  }
  return 0;
}
