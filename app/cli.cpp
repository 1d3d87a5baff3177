#include "cli.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>

namespace basrelief::cli {

namespace fs = std::filesystem;

Progress::Progress(bool quiet) : show_(!quiet && ::isatty(STDERR_FILENO)), quiet_(quiet) {
  // The tests' knob (the bar of a short run on a pseudo-terminal): seconds before a stage shows.
  if (const char* after = std::getenv("BASRELIEF_PROGRESS_AFTER")) show_after_ = std::atof(after);
  if (show_) ticker_ = std::thread([this] { tick(); });
}

Progress::~Progress() {
  if (!show_) return;
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
    clear_locked();
  }
  wake_.notify_all();
  ticker_.join();
}

void Progress::operator()(const std::string& stage, double fraction) {
  if (!show_) return;
  const std::lock_guard<std::mutex> lock(mutex_);
  const auto it = std::find_if(active_.rbegin(), active_.rend(),
                               [&](const Active& a) { return a.name == stage; });
  if (fraction <= 0) {
    if (it != active_.rend()) active_.erase(std::next(it).base());
    active_.push_back({stage, Clock::now(), -1});
  } else if (fraction >= 1) {
    if (it == active_.rend()) return;
    const double s = seconds_since(it->start);
    active_.erase(std::next(it).base());
    if (s >= show_after_) {
      clear_locked();
      std::fprintf(stderr, "%s: %.2f s\n", stage.c_str(), s);
    }
  } else if (it != active_.rend()) {
    it->fraction = fraction;
  }
}

ProgressCallback Progress::callback() {
  if (!show_) return {};
  return [this](const std::string& stage, double fraction) { (*this)(stage, fraction); };
}

void Progress::begin(const std::string& stage) {
  start_ = Clock::now();
  (*this)(stage, 0.0);
  stage_ = stage;
}

double Progress::end() {
  (*this)(stage_, 1.0);
  return seconds_since(start_);
}

void Progress::note(const std::string& text) const {
  if (quiet_) return;
  const std::lock_guard<std::mutex> lock(mutex_);
  clear_locked();
  std::fprintf(stderr, "%s\n", text.c_str());
}

void Progress::tick() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stop_) {
    wake_.wait_for(lock, std::chrono::milliseconds(100));
    if (!stop_) draw_locked();
  }
}

void Progress::draw_locked() const {
  if (active_.empty()) return;
  const Active& a = active_.back();
  const double s = seconds_since(a.start);
  if (s < show_after_) return;
  std::string line = "\r\033[K" + a.name;
  if (a.fraction >= 0) {
    const int width = 30, filled = static_cast<int>(a.fraction * width + 0.5);
    char percent[16];
    std::snprintf(percent, sizeof percent, "] %3d%%", static_cast<int>(a.fraction * 100 + 0.5));
    line += " [" + std::string(filled, '#') + std::string(width - filled, ' ') + percent;
  }
  char seconds[32];
  std::snprintf(seconds, sizeof seconds, " %.1f s", s);
  line += seconds;
  std::fputs(line.c_str(), stderr);
  std::fflush(stderr);
  drawn_ = true;
}

void Progress::clear_locked() const {
  if (!drawn_) return;
  std::fputs("\r\033[K", stderr);
  drawn_ = false;
}

void add_view_options(CLI::App* command, ViewOptions& view) {
  command
      ->add_option("--size", view.size,
                   "View (model input): pixels of the rendered image's longest side")
      ->capture_default_str();
  command
      ->add_option("--view", view.view,
                   "View (model input): front, back, left, right, top or bottom")
      ->check(CLI::IsMember({"front", "back", "left", "right", "top", "bottom"}))
      ->capture_default_str();
  command->add_option("--azimuth", view.azimuth,
                      "View (model input): degrees around the up axis (0 = front, 90 = right)");
  command->add_option("--elevation", view.elevation,
                      "View (model input): degrees above the horizon");
  command->add_flag("--flat", view.flat,
                    "View (model input): facet normals instead of smooth vertex normals");
  command
      ->add_option("--up", view.up,
                   "View (model input): the model's up axis, e.g. 0,0,1 (default 0,1,0)")
      ->delimiter(',')
      ->expected(3);
}

void add_background_option(CLI::App* command, std::string& background) {
  command
      ->add_option("--background", background,
                   "What is background (height 0): auto (--mask, else alpha, else the region of "
                   "the border's one uniform colour, else none), none (every pixel is object), "
                   "mask (needs --mask), or a colour: white, black, grey, #rrggbb, r,g,b (0-255)")
      ->capture_default_str();
}

RenderOptions render_options(const ViewOptions& cmd) {
  RenderOptions o;
  o.size = cmd.size;
  o.view = cmd.view;
  o.flat = cmd.flat;
  if (!cmd.up.empty()) {
    if (cmd.up.size() != 3 || !(Eigen::Vector3d(cmd.up[0], cmd.up[1], cmd.up[2]).norm() > 0))
      throw InvalidInputError("--up takes three numbers, not all zero, such as 0,0,1");
    o.up = Eigen::Vector3d(cmd.up[0], cmd.up[1], cmd.up[2]);
  }
  if (cmd.azimuth || cmd.elevation) {
    o.use_angles = true;
    o.azimuth_deg = cmd.azimuth.value_or(0.0);
    o.elevation_deg = cmd.elevation.value_or(0.0);
  }
  return o;
}

void require_writable(const std::string& path, const std::string& what) {
  const fs::path p(path);
  const fs::path folder = p.has_parent_path() ? p.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(folder, ec))
    throw IOError("cannot write " + what + " '" + path + "': folder '" + folder.string() +
                  "' does not exist");
  if (fs::is_directory(p, ec))
    throw IOError("cannot write " + what + " '" + path + "': it is a folder");
}

std::string lower_ext(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  for (auto& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

int run_with_exit_codes(const std::function<int()>& run) {
  try {
    return run();
  } catch (const SolverError& e) {
    std::fprintf(stderr, "basrelief: solver failed: %s\n", e.what());
    return 3;
  } catch (const InvalidInputError& e) {
    const std::string flag = flag_of(e.parameter());
    std::fprintf(stderr, "basrelief: %s%s\n", e.what(),
                 flag.empty() ? "" : (" (" + flag + ")").c_str());
    return 2;
  } catch (const Error& e) {
    std::fprintf(stderr, "basrelief: %s\n", e.what());
    return 2;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "basrelief: out of memory (try a smaller image)\n");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "basrelief: internal error: %s\n", e.what());
    return 1;
  }
}

std::string flag_of(const std::string& parameter) {
  static const std::map<std::string, std::string> flags = {
      {"beta", "--beta"},
      {"delta", "--delta"},
      {"max_slope", "--max-slope"},
      {"density_scale", "--density-scale"},
      {"cvt_iterations", "--cvt-iterations"},
      {"levels", "--k"},
      {"triangles", "--triangles"},
      {"max_error", "--max-error"},
      {"scale.height", "--height"},
      {"scale.width_mm", "--width-mm"},
      {"base", "--base"},
      {"max_pixels", "--max-pixels"},
      {"max_memory", "--max-memory"},
      {"size", "--size"},
      {"up", "--up"},
      {"view", "--view"},
      {"mesh", "--mesh"},
      {"canny_low", "--canny-low"},
      {"canny_high", "--canny-high"},
      {"mask_path", "--mask"},
      {"background", "--background"},
      {"bits", "--bits"},
      {"method", "--method"},
      {"depth_scale", "--depth-scale"},
      {"depth_filter.blur_sigma", "--blur"},
      {"depth_filter.gamma", "--gamma"},
      {"weyrich.alpha", "--weyrich-alpha"},
      {"weyrich.tau", "--weyrich-tau"},
      {"weyrich.silhouette_step", "--weyrich-step"},
      {"weyrich.unsharp_sigma", "--weyrich-sigma"},
      {"weyrich.unsharp_gain", "--weyrich-gain"},
      {"sun.windows", "--sun-windows"},
      {"sun.clip", "--sun-clip"},
      {"sun.bins", "--sun-bins"},
      {"sun.weight_power", "--sun-weight"},
      {"sun.height", "--sun-height"},
      {"ji.max_slope", "--ji-max-slope"},
      {"ji.alpha", "--ji-alpha"},
      {"ji.style", "--ji-style"},
      {"ji.target_height", "--ji-height"},
      {"ji.outline_step", "--ji-outline-step"},
      {"ji.layer_step", "--ji-layer-step"},
      {"ji.layers", "--layers"},
  };
  const auto it = flags.find(parameter);
  return it == flags.end() ? std::string() : it->second;
}

}  // namespace basrelief::cli
