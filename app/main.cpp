// The basrelief command line: one subcommand a file (relief_command.cpp, render_command.cpp),
// each options in, one library call, files out. Here: the heap, the parser, and the one place
// where errors become a line on stderr and an exit code: 0 done, 2 bad input or unwritable
// output, 3 the solver failed, 1 anything unexpected.

#include <omp.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "basrelief/types.h"
#include "cli.h"
#include "heap.h"
#include "output_files.h"

namespace br = basrelief;
namespace cli = basrelief::cli;

int main(int argc, char** argv) {
  // The studio runs for hours with sessions coming and going: it gives freed memory back to the
  // system, which prepare_heap's settings (for one run) would keep.
  const bool studio = argc > 1 && std::string(argv[1]) == "studio";
  if (studio)
    basrelief::cli::prepare_server_heap();
  else
    basrelief::cli::prepare_heap();
  basrelief::cli::install_signal_cleanup();
  CLI::App app{"basrelief: bas-relief meshes from normal images"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "basrelief 0.1.0");

  // Only the subcommand asked for is built when the first argument names one: CLI11 checks each
  // new option's names against all before it, and building all five parsers cost 5.7 M
  // instructions, a fifth of `basrelief --version` (callgrind). Anything else (no subcommand,
  // --help, a typo) gets them all, and `basrelief --version` none.
  using Adder = cli::Command (*)(CLI::App&, char**);
  const std::vector<std::pair<std::string, Adder>> adders = {
      {"relief", [](CLI::App& a, char**) { return cli::add_relief_command(a); }},
      {"render", [](CLI::App& a, char**) { return cli::add_render_command(a); }},
      {"preview", [](CLI::App& a, char**) { return cli::add_preview_command(a); }},
      {"compare", [](CLI::App& a, char**) { return cli::add_compare_command(a); }},
      {"batch", [](CLI::App& a, char**) { return cli::add_batch_command(a); }},
#ifdef BASRELIEF_STUDIO
      {"studio", [](CLI::App& a, char** v) { return cli::add_studio_command(a, v); }},
#endif
  };
  const bool named = argc > 1 && std::any_of(adders.begin(), adders.end(), [&](const auto& adder) {
                       return adder.first == argv[1];
                     });
  const bool version_only = argc == 2 && std::string(argv[1]) == "--version";
  std::vector<cli::Command> commands;
  for (const auto& [name, add] : adders)
    if (!version_only && (!named || name == argv[1])) commands.push_back(add(app, argv));
  const char* exit_codes =
      "Exit codes: 0 done; 2 bad input, a bad option value or an output that cannot be written "
      "(one line on stderr, nothing written); 3 the solver failed on a valid problem; 1 a bug "
      "(please report it).";
  app.footer(exit_codes);
  // The process's thread count is the front end's to set (the library never touches it): the
  // library's results do not depend on it (deterministic reductions), only its speed does.
  int threads = 0;
  for (const cli::Command& command : commands) {
    command.app
        ->add_option("--threads", threads,
                     "Threads for the parallel stages (default: all cores, or OMP_NUM_THREADS); "
                     "results do not depend on it")
        ->check(CLI::Range(1, 1024));
    command.app->set_version_flag("--version", "basrelief 0.1.0");
    command.app->footer(exit_codes);
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // The subcommand the error belongs to, when one was recognised before it.
    std::string help = "basrelief --help";
    for (const cli::Command& command : commands)
      if (command.app->count() > 0) help = "basrelief " + command.app->get_name() + " --help";
    std::fprintf(stderr, "basrelief: %s (see %s)\n", e.what(), help.c_str());
    return 2;
  }

  if (threads > 0) omp_set_num_threads(threads);
  return cli::run_with_exit_codes([&] {
    for (const cli::Command& command : commands)
      if (command.app->parsed()) return command.run();
    return 0;
  });
}
