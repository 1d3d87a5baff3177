#pragma once
// What the subcommands share: progress on a terminal, the view options of a model, output path
// checks, and the flag names of the library's option fields.

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "basrelief/render.h"
#include "basrelief/types.h"

namespace basrelief::cli {

using Clock = std::chrono::steady_clock;

inline double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// Stage lines and a progress bar on stderr when it is a terminal, unless --quiet; fed by the
// library's progress callbacks and by the CLI's own stages (load, write).
class Progress {
 public:
  explicit Progress(bool quiet) : show_(!quiet && ::isatty(STDERR_FILENO)), quiet_(quiet) {}

  // The library's callback: a stage at fraction 0 starts, at 1 ends; in between, the bar moves.
  void operator()(const std::string& stage, double fraction) {
    if (!show_) return;
    const auto now = Clock::now();
    if (fraction <= 0) {
      started_[stage] = now;
      draw(stage, 0);
    } else if (fraction >= 1) {
      const auto it = started_.find(stage);
      const double s = it == started_.end() ? 0.0 : seconds_since(it->second);
      std::fprintf(stderr, "\r\033[K%s: %.2f s\n", stage.c_str(), s);
      last_draw_ = {};
    } else if (now - last_draw_ > std::chrono::milliseconds(100)) {
      draw(stage, fraction);
    }
  }
  ProgressCallback callback() {
    if (!show_) return {};
    return [this](const std::string& stage, double fraction) { (*this)(stage, fraction); };
  }
  void begin(const std::string& stage) {
    start_ = Clock::now();
    (*this)(stage, 0.0);
    stage_ = stage;
  }
  double end() {
    (*this)(stage_, 1.0);
    return seconds_since(start_);
  }
  // Information the user should see even when piped (decisions made for them).
  void note(const std::string& text) const {
    if (!quiet_) std::fprintf(stderr, "%s\n", text.c_str());
  }

 private:
  void draw(const std::string& stage, double fraction) {
    last_draw_ = Clock::now();
    const int width = 30, filled = static_cast<int>(fraction * width + 0.5);
    std::fprintf(stderr, "\r\033[K%s [%s%s] %3d%%", stage.c_str(), std::string(filled, '#').c_str(),
                 std::string(width - filled, ' ').c_str(), static_cast<int>(fraction * 100 + 0.5));
    std::fflush(stderr);
  }
  bool show_, quiet_;
  std::map<std::string, Clock::time_point> started_;
  Clock::time_point last_draw_{}, start_{};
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
/// The view of a preview: straight on, or oblique from below-left so the height shows (Fig. 8f).
RenderOptions preview_view(bool oblique, int size);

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

}  // namespace basrelief::cli
