#pragma once
// The relief command's options and run, for the commands that share them (batch runs it once per
// input with the same options).

#include <CLI/CLI.hpp>
#include <memory>
#include <string>
#include <vector>

namespace basrelief::cli {

/// Every option of `basrelief relief` (defined in relief_command.cpp).
struct ReliefCommand;

std::shared_ptr<ReliefCommand> make_relief_command();
/// Adds every relief option but INPUT and -o to `app`, bound to `cmd`.
void add_relief_options(CLI::App* app, ReliefCommand& cmd);
/// After parsing: notes which options the command line gave (they choose the default mesh).
void note_given_options(const CLI::App& app, ReliefCommand& cmd);
/// run_relief on `base` with another input, mesh output and report.
int run_relief_for(const ReliefCommand& base, const std::string& input, const std::string& output,
                   const std::string& report);
/// The flags given that name one file (--mask, --heightmap, ...): they cannot serve many inputs.
std::vector<std::string> single_path_options(const ReliefCommand& cmd);
/// ".stl" unless --format says otherwise.
std::string mesh_extension(const ReliefCommand& cmd);
bool is_quiet(const ReliefCommand& cmd);
/// Runs the command: reads, makes the relief, writes every output. Returns the exit code (0);
/// \throw as the library, for main's mapping to exit codes.
int run_relief(const ReliefCommand& cmd);

}  // namespace basrelief::cli
