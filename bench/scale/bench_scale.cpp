// How the command scales with the image (issue 14): a shared model rendered by the command itself
// at 1024, 2048, 4096 and 8192 px, then `basrelief relief` in each mesh mode as a whole process
// (wall, CPU, peak memory, bytes and nanoseconds per pixel), beside numpy's FFT integration
// (Frankot-Chellappa, frankot_chellappa.py) of the same normal image run in the same way, so that
// the machine's speed cancels in the ratio. Runs are interleaved per size (FFT, adaptive, full,
// error, then again) and the table gives medians. Stage times come from one extra run per mode
// with --report.
//
//   bench_scale [--sizes 1024,2048,4096,8192] [--repeats N] [--large-repeats N] [--model PATH]
//               [--keep DIR] [--threads N]
//     --sizes          longest sides of the renders (default 1024,2048,4096,8192)
//     --repeats        runs of each process up to 4096 px (default 3)
//     --large-repeats  runs of each process above 4096 px (default 1)
//     --model          the model rendered (default the shared armadillo)
//     --keep           write the renders to DIR and keep them
//     --threads        passed to the command's --threads (default: the command's default)
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "bench_util.h"

namespace br = basrelief;

namespace {

// A normal image as a .npy file of float32 (rows, cols, 3), for frankot_chellappa.py: numpy
// reads it without an image library, which Debian's python3 does not have.
void write_npy(const std::string& path, const br::NormalImage& image) {
  std::ostringstream header;
  header << "{'descr': '<f4', 'fortran_order': False, 'shape': (" << image.height << ", "
         << image.width << ", 3), }";
  std::string h = header.str();
  const std::size_t preamble = 10;  // magic, version, header length
  h.append(64 - (preamble + h.size() + 1) % 64, ' ');
  h.push_back('\n');
  std::ofstream out(path, std::ios::binary);
  out.write("\x93NUMPY\x01\x00", 8);
  const std::uint16_t length = static_cast<std::uint16_t>(h.size());
  out.put(static_cast<char>(length & 0xff));
  out.put(static_cast<char>(length >> 8));
  out.write(h.data(), static_cast<std::streamsize>(h.size()));
  out.write(reinterpret_cast<const char*>(image.normals.data()),
            static_cast<std::streamsize>(image.normals.size() * sizeof(Eigen::Vector3f)));
  if (!out) throw std::runtime_error("cannot write " + path);
}

struct Mode {
  std::string name;
  std::vector<std::string> args;
};

// Error mode's budget: the 250k triangles at 1024 px, growing with the pixels up to 2M.
long error_triangles(int size) {
  const double scaled = 250000.0 * (size / 1024.0) * (size / 1024.0);
  return static_cast<long>(std::min(scaled, 2.0e6));
}

std::vector<Mode> modes_for(int size) {
  return {{"adaptive k=5/9", {"--mesh", "adaptive"}},
          {"full", {"--mesh", "full"}},
          {"error " + std::to_string(error_triangles(size) / 1000) + "k",
           {"--mesh", "error", "--triangles", std::to_string(error_triangles(size))}}};
}

std::vector<int> parse_sizes(const std::string& text) {
  std::vector<int> sizes;
  std::stringstream in(text);
  for (std::string item; std::getline(in, item, ',');) sizes.push_back(std::stoi(item));
  return sizes;
}

// The report's stage seconds as "stage 1.23, ..." for the stages that take at least 2% of the
// total (the rest are noise at this scale).
std::string stage_text(const std::string& report_path) {
  std::ifstream in(report_path);
  const nlohmann::json report = nlohmann::json::parse(in);
  const auto& seconds = report.at("seconds");
  const double total = seconds.value("total", 0.0);
  std::string text;
  for (const auto& [stage, value] : seconds.items()) {
    const double s = value.get<double>();
    if (stage == "total" || stage == "appearance" || stage == "check" || s < 0.02 * total) continue;
    char item[64];
    std::snprintf(item, sizeof item, "%s%s %.2f", text.empty() ? "" : ", ", stage.c_str(), s);
    text += item;
  }
  return text;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> sizes = {1024, 2048, 4096, 8192};
  int repeats = 3, large_repeats = 1;
  std::string model = std::string(BASRELIEF_DATA_DIR) + "/models/armadillo.obj", keep, threads;
  for (int i = 1; i < argc; ++i) {
    const auto value = [&] { return i + 1 < argc ? std::string(argv[++i]) : std::string(); };
    if (!std::strcmp(argv[i], "--sizes")) {
      sizes = parse_sizes(value());
    } else if (!std::strcmp(argv[i], "--repeats")) {
      repeats = std::max(1, std::atoi(value().c_str()));
    } else if (!std::strcmp(argv[i], "--large-repeats")) {
      large_repeats = std::max(1, std::atoi(value().c_str()));
    } else if (!std::strcmp(argv[i], "--model")) {
      model = value();
    } else if (!std::strcmp(argv[i], "--keep")) {
      keep = value();
    } else if (!std::strcmp(argv[i], "--threads")) {
      threads = value();
    } else {
      std::fprintf(stderr,
                   "usage: bench_scale [--sizes 1024,2048,...] [--repeats N] [--large-repeats N] "
                   "[--model PATH] [--keep DIR] [--threads N]\n");
      return 2;
    }
  }
  if (!std::filesystem::exists(model)) {
    std::printf("bench_scale: skipped: %s is absent (the shared data)\n", model.c_str());
    return 0;
  }
  const std::string cli = BASRELIEF_CLI;
  const std::string python = BASRELIEF_PYTHON;
  const std::string fft = std::string(BASRELIEF_BENCH_SCALE_DIR) + "/frankot_chellappa.py";

  try {
    bench::TempDir temp;
    const std::string dir = keep.empty() ? temp.path.string() : keep;
    std::filesystem::create_directories(dir);

    // Start-up: the command's own cost, and a 64 x 64 relief from end to end.
    const std::string small = dir + "/scale-64.png";
    bench::run_process({cli, "render", model, "-o", small, "--size", "64", "-q"});
    std::vector<bench::ProcessRun> version_runs, small_runs;
    for (int r = 0; r < 11; ++r) {
      version_runs.push_back(bench::run_process({cli, "--version"}));
      small_runs.push_back(
          bench::run_process({cli, "relief", small, "-o", dir + "/scale-64.stl", "-q"}));
    }
    const bench::ProcessRun version = bench::medians(version_runs);
    const bench::ProcessRun tiny = bench::medians(small_runs);
    std::printf(
        "Start-up (medians of 11): `basrelief --version` %.1f ms, %ld MB; a 64 x 64 "
        "relief (default options) %.1f ms, %ld MB\n\n",
        1e3 * version.wall, version.peak_kb / 1024, 1e3 * tiny.wall, tiny.peak_kb / 1024);

    std::printf(
        "Whole processes; medians of %d runs (%d above 4096 px), interleaved per size. "
        "FFT = numpy's Frankot-Chellappa integration of the same normal image (%s).\n\n",
        repeats, large_repeats, python.c_str());
    std::printf(
        "| image | mode | wall s | CPU s | peak MB | B/px | ns/px | x FFT | x 1024 px | "
        "stages (s, one run with --report) |\n");
    std::printf("|---|---|---:|---:|---:|---:|---:|---:|---:|---|\n");
    std::map<std::string, double> wall_at_first;
    for (const int size : sizes) {
      const std::string png = dir + "/scale-" + std::to_string(size) + ".png";
      const std::string npy = dir + "/scale-" + std::to_string(size) + ".npy";
      bench::run_process({cli, "render", model, "-o", png, "--size", std::to_string(size), "-q"});
      long pixels = 0;
      int width = 0, height = 0;
      const bench::ChildResult info = bench::run_in_child([&] {
        br::LoadOptions load;
        load.max_pixels = std::size_t{1} << 28;  // the command's limit is its own --max-pixels
        const br::NormalImage image = br::load_normal_image(png, load);
        write_npy(npy, image);
        return std::to_string(image.width) + " " + std::to_string(image.height);
      });
      std::sscanf(info.text.c_str(), "%d %d", &width, &height);
      pixels = static_cast<long>(width) * height;

      const std::vector<Mode> modes = modes_for(size);
      const auto relief_args = [&](const Mode& mode) {
        std::vector<std::string> args = {cli, "relief", png, "-o", dir + "/scale.stl", "-q"};
        args.insert(args.end(), mode.args.begin(), mode.args.end());
        if (!threads.empty()) args.insert(args.end(), {"--threads", threads});
        return args;
      };
      std::vector<bench::ProcessRun> fft_runs;
      std::vector<std::vector<bench::ProcessRun>> mode_runs(modes.size());
      const int n = size > 4096 ? large_repeats : repeats;
      for (int r = 0; r < n; ++r) {
        fft_runs.push_back(bench::run_process({python, fft, npy, dir + "/fft-heights.npy"}));
        for (std::size_t m = 0; m < modes.size(); ++m)
          mode_runs[m].push_back(bench::run_process(relief_args(modes[m])));
      }
      // Growth against the first size measured, per kind of run (the error budget grows).
      const auto growth = [&](const std::string& kind, double wall) {
        if (!wall_at_first.count(kind)) wall_at_first[kind] = wall;
        char text[32];
        std::snprintf(text, sizeof text, "%.1f", wall / wall_at_first[kind]);
        return std::string(text);
      };
      const bench::ProcessRun f = bench::medians(fft_runs);
      const std::string image_text = std::to_string(width) + " x " + std::to_string(height);
      const auto bytes_per_pixel = [&](long kb) {
        return 1024.0 * static_cast<double>(kb) / static_cast<double>(pixels);
      };
      std::printf("| %s | FFT integration | %.2f | %.2f | %ld | %.0f | %.0f | 1.00 | %s | |\n",
                  image_text.c_str(), f.wall, f.cpu, f.peak_kb / 1024, bytes_per_pixel(f.peak_kb),
                  1e9 * f.wall / static_cast<double>(pixels), growth("fft", f.wall).c_str());
      for (std::size_t m = 0; m < modes.size(); ++m) {
        const bench::ProcessRun run = bench::medians(mode_runs[m]);
        std::vector<std::string> report_args = relief_args(modes[m]);
        report_args.insert(report_args.end(),
                           {"--report", dir + "/scale-report.json", "--no-compare-full"});
        bench::run_process(report_args);
        std::printf("| %s | %s | %.2f | %.2f | %ld | %.0f | %.0f | %.2f | %s | %s |\n",
                    image_text.c_str(), modes[m].name.c_str(), run.wall, run.cpu,
                    run.peak_kb / 1024, bytes_per_pixel(run.peak_kb),
                    1e9 * run.wall / static_cast<double>(pixels), run.wall / f.wall,
                    growth(modes[m].args[1], run.wall).c_str(),
                    stage_text(dir + "/scale-report.json").c_str());
        std::fflush(stdout);
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_scale: %s\n", e.what());
    return 1;
  }
  return 0;
}
