#pragma once
// What the subcommands share: progress on a terminal, the view options of a model, output path
// checks, and the flag names of the library's option fields.

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "basrelief/render.h"
#include "basrelief/types.h"

namespace basrelief::cli {

using Clock = std::chrono::steady_clock;

inline double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// A progress bar on stderr when it is a terminal, unless --quiet: fed by the library's progress
// callbacks and by the CLI's own stages (load, write). A stage shows once it has run for half a
// second (a bar with its fraction where the stage reports one, else its time), and leaves one
// line with its time when it ends; shorter stages leave nothing. A ticker thread redraws the
// bar, so stages that report only their start and end show too. Piped or quiet: no bar, no
// stage lines, not a byte; notes (decisions made for the user) are printed unless quiet.
class Progress {
 public:
  explicit Progress(bool quiet);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  // The library's callback: a stage at fraction 0 starts, at 1 ends; in between, the bar moves.
  void operator()(const std::string& stage, double fraction);
  ProgressCallback callback();
  void begin(const std::string& stage);
  double end();
  // Information the user should see even when piped (decisions made for them).
  void note(const std::string& text) const;

 private:
  struct Active {
    std::string name;
    Clock::time_point start;
    double fraction = -1;  // < 0: the stage has not reported one
  };
  void tick();
  void draw_locked() const;
  void clear_locked() const;
  bool show_, quiet_;
  double show_after_ = 0.5;  // seconds a stage runs before it shows
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::thread ticker_;
  bool stop_ = false;
  std::vector<Active> active_;  // started and not ended, innermost last
  mutable bool drawn_ = false;  // a bar is on stderr's last line
  Clock::time_point start_{};
  std::string stage_;
};

/// How to look at a 3D model (render, preview, and relief from a model).
struct ViewOptions {
  int size = 1024;
  std::string view = "front";
  std::optional<double> azimuth, elevation;
  std::vector<double> up;
  bool flat = false;
};
/// Adds --size, --view, --azimuth, --elevation, --flat and --up to a subcommand.
void add_view_options(CLI::App* command, ViewOptions& view);
RenderOptions render_options(const ViewOptions& view);

/// Adds --background (auto, none, mask or a colour) to a subcommand that reads images.
void add_background_option(CLI::App* command, std::string& background);

/// \throw IOError unless `path` can be written (its folder exists and it is not a folder).
void require_writable(const std::string& path, const std::string& what);
std::string lower_ext(const std::string& path);

/// The flag of a library option field named by InvalidInputError::parameter(), or "".
std::string flag_of(const std::string& parameter);

/// Runs `run`, mapping the library's exceptions to one line on stderr and an exit code: 2 bad input
/// or unwritable output, 3 the solver failed, 1 anything unexpected.
int run_with_exit_codes(const std::function<int()>& run);

/// A subcommand: its parser, and what runs when it was given (returns the exit code).
struct Command {
  CLI::App* app = nullptr;
  std::function<int()> run;
};
Command add_relief_command(CLI::App& app);
Command add_render_command(CLI::App& app);
Command add_preview_command(CLI::App& app);
Command add_compare_command(CLI::App& app);
Command add_batch_command(CLI::App& app);
/// `basrelief studio`: in `basrelief` it starts `basrelief-studio` from the same folder with
/// `argv`; in `basrelief-studio` (BASRELIEF_STUDIO_SERVER) it runs the server.
Command add_studio_command(CLI::App& app, char** argv);

}  // namespace basrelief::cli
