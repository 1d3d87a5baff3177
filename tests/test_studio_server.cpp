// `basrelief studio` end to end: the real binary on an ephemeral loopback port, driven over HTTP.
// Hostile requests (bad JSON, huge uploads, path traversal, unknown ids), the meshes it serves
// against the command line's, undo and redo, stale and bounded sessions, and a load of 20
// concurrent sessions with the server's memory measured before and after.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "basrelief/types.h"
#include "test_helpers.h"

// After Eigen (see app/studio/studio_server.cpp).
#include <httplib.h>

namespace {

using json = nlohmann::json;
namespace bt = basrelief::testing;

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// The studio as a child process; its port is read from the URL it prints.
class Studio {
 public:
  explicit Studio(const std::vector<std::string>& extra = {}) {
    int out[2];
    if (::pipe(out) != 0) throw std::runtime_error("pipe");
    pid_ = ::fork();
    if (pid_ == 0) {
      ::dup2(out[1], 1);
      ::close(out[0]);
      std::vector<std::string> args = {BASRELIEF_CLI, "studio", "--port", "0"};
      args.insert(args.end(), extra.begin(), extra.end());
      std::vector<char*> argv;
      for (std::string& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    ::close(out[1]);
    std::string line;
    char c;
    while (::read(out[0], &c, 1) == 1 && c != '\n') line += c;
    ::close(out[0]);
    url_ = line.substr(line.find("http://") == std::string::npos ? 0 : line.find("http://"));
    const auto colon = line.rfind(':');
    if (colon == std::string::npos) throw std::runtime_error("studio printed: " + line);
    port_ = std::stoi(line.substr(colon + 1));
  }
  ~Studio() {
    if (pid_ > 0) stop();
  }
  // Stops the server with SIGTERM and returns its exit status (0 when it stopped cleanly). A
  // server still running 20 s later is killed (status 128 + 9), so that a hung server fails its
  // test instead of outliving it.
  int stop() {
    ::kill(pid_, SIGTERM);
    int status = 0;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (::waitpid(pid_, &status, WNOHANG) == 0) {
      if (std::chrono::steady_clock::now() > deadline) {
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, &status, 0);
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }
  [[nodiscard]] httplib::Client client() const {
    httplib::Client c("127.0.0.1", port_);
    c.set_read_timeout(60);
    c.set_write_timeout(60);
    return c;
  }
  // Resident memory of the server, in bytes.
  [[nodiscard]] long rss() const {
    std::ifstream status("/proc/" + std::to_string(pid_) + "/status");
    std::string key;
    long kb = -1;
    while (status >> key) {
      if (key == "VmRSS:") {
        status >> kb;
        break;
      }
      std::getline(status, key);
    }
    return kb * 1024;
  }
  [[nodiscard]] int port() const { return port_; }
  [[nodiscard]] const std::string& url() const { return url_; }

 private:
  pid_t pid_ = -1;
  int port_ = 0;
  std::string url_;
};

const std::string& example() {
  static const std::string bytes = read_file(BASRELIEF_EXAMPLE);
  return bytes;
}

std::string encode_url(const std::string& text) {
  std::string out;
  for (unsigned char c : text) {
    if (std::isalnum(c) || c == '-' || c == '_' || c == '.') {
      out += static_cast<char>(c);
    } else {
      char hex[4];
      std::snprintf(hex, sizeof hex, "%%%02X", c);
      out += hex;
    }
  }
  return out;
}

// Creates a session from the example; returns its figures (with "id").
json create(httplib::Client& c, const json& params = json::object()) {
  const std::string path = "/api/session?params=" + encode_url(params.dump());
  auto res = c.Post(path.c_str(), example(), "application/octet-stream");
  if (!res) throw std::runtime_error("create: no answer (" + httplib::to_string(res.error()) + ")");
  if (res->status != 201)
    throw std::runtime_error("create: " + std::to_string(res->status) + " " + res->body);
  return json::parse(res->body);
}

std::string session_path(const json& figures, const std::string& what) {
  return "/api/session/" + figures["id"].get<std::string>() + what;
}

// The relief binary's vertices (x, y, z floats).
std::vector<float> relief_vertices(const std::string& body) {
  std::uint32_t nv = 0;
  std::memcpy(&nv, body.data() + 4, 4);
  std::vector<float> v(3 * std::size_t{nv});
  std::memcpy(v.data(), body.data() + 12, v.size() * sizeof(float));
  return v;
}

TEST(StudioServer, ServesThePageAndRefusesEveryOtherPath) {
  Studio studio;
  auto c = studio.client();
  auto page = c.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_NE(page->body.find("studio.js"), std::string::npos);
  EXPECT_EQ(c.Get("/three/three.module.js")->status, 200);
  EXPECT_EQ(c.Get("/examples/medallion.png")->body, example());
  for (const char* path : {"/../../../../etc/passwd", "/%2e%2e/%2e%2e/%2e%2e/etc/passwd",
                           "/..%2f..%2f..%2fetc%2fpasswd", "/three/../../../../etc/passwd",
                           "/three/%2E%2E/%2E%2E/etc/passwd", "//etc/passwd",
                           "/api/../../etc/passwd", "/examples/../CMakeLists.txt", "/studio.js/..",
                           "/web/index.html", "/%00", "/etc/passwd", "/index.html%00.png"}) {
    auto res = c.Get(path);
    ASSERT_TRUE(res) << path;
    EXPECT_EQ(res->status, 404) << path;
    EXPECT_EQ(res->body.find("root:"), std::string::npos) << path;
    EXPECT_TRUE(json::parse(res->body).contains("error")) << path;
  }
  EXPECT_EQ(c.Post("/index.html", "x", "text/plain")->status, 404);
  EXPECT_EQ(c.Post("/api/nothing", "{}", "application/json")->status, 404);
}

TEST(StudioServer, RefusesBadRequestsWithAClearError) {
  Studio studio;
  auto c = studio.client();
  const json f = create(c);
  const auto params = session_path(f, "/params"), stroke = session_path(f, "/stroke");
  const auto status_of = [&](const std::string& path, const std::string& body) {
    auto res = c.Post(path.c_str(), body, "application/json");
    EXPECT_TRUE(res);
    if (res && res->status != 200) {
      EXPECT_TRUE(json::parse(res->body).contains("error")) << res->body;
    }
    return res ? res->status : -1;
  };
  EXPECT_EQ(status_of(params, "{not json"), 400);
  EXPECT_EQ(status_of(params, ""), 400);
  EXPECT_EQ(status_of(params, "[1, 2]"), 400);
  EXPECT_EQ(status_of(params, R"({"bogus": 1})"), 400);
  EXPECT_EQ(status_of(params, R"({"beta": "a lot"})"), 400);
  EXPECT_EQ(status_of(params, R"({"mesh": "hexagons"})"), 400);
  EXPECT_EQ(status_of(params, R"({"k": "-1"})"), 400);
  EXPECT_EQ(status_of(params, R"({"width_mm": -5})"), 400);
  EXPECT_EQ(status_of(params, R"({"triangles": 2.5})"), 400);
  EXPECT_EQ(status_of(stroke, R"({"brush": "explode", "points": [[1, 1]]})"), 400);
  EXPECT_EQ(status_of(stroke, R"({"brush": "raise", "radius": -3, "points": [[1, 1]]})"), 400);
  EXPECT_EQ(status_of(stroke, R"({"brush": "raise", "strength": 7, "points": [[1, 1]]})"), 400);
  EXPECT_EQ(status_of(stroke, R"({"brush": "raise", "points": []})"), 400);
  EXPECT_EQ(status_of(stroke, R"({"brush": "raise", "points": [[1, "x"]]})"), 400);
  EXPECT_EQ(status_of(stroke, R"({"brush": "raise", "points": [[1e300, 1]]})"), 400);
  auto parameter = c.Post(params.c_str(), R"({"beta": "a lot"})", "application/json");
  EXPECT_EQ(json::parse(parameter->body)["parameter"], "beta");
  // Nothing to undo yet: a conflict, not a crash.
  EXPECT_EQ(status_of(session_path(f, "/undo"), ""), 409);
  EXPECT_EQ(c.Get((session_path(f, "/mesh") + "?format=dwg").c_str())->status, 400);
  // Bodies that are not images.
  EXPECT_EQ(c.Post("/api/session", "not an image", "application/octet-stream")->status, 400);
  EXPECT_EQ(c.Post("/api/session", "", "application/octet-stream")->status, 400);
  EXPECT_EQ(c.Post("/api/session", example().substr(0, 2000), "application/octet-stream")->status,
            400);
  EXPECT_EQ(
      c.Post("/api/session?kind=model&ext=exe", "solid x", "application/octet-stream")->status,
      400);
  EXPECT_EQ(c.Post("/api/session?kind=spreadsheet", example(), "application/octet-stream")->status,
            400);
  // The session survived all of it.
  EXPECT_EQ(c.Get(session_path(f, "/figures").c_str())->status, 200);
}

TEST(StudioServer, ListensOnLoopbackByDefault) {
  Studio studio;
  EXPECT_EQ(studio.url().rfind("http://127.0.0.1:", 0), 0u) << studio.url();
}

// A model upload is rendered (through a temporary file the server names and removes).
TEST(StudioServer, RendersAnUploadedModel) {
  Studio studio;
  auto c = studio.client();
  // A square pyramid with its apex at +z, rendered from above.
  const std::string obj =
      "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nv 0 0 1\n"
      "f 1 2 5\nf 2 3 5\nf 3 4 5\nf 4 1 5\nf 1 4 3\nf 1 3 2\n";
  auto res =
      c.Post("/api/session?kind=model&ext=obj&view=top&size=64", obj, "application/octet-stream");
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 201) << res->body;
  const json f = json::parse(res->body);
  EXPECT_EQ(f["width"], 64);
  EXPECT_GT(f["facets"].get<int>(), 0);
  EXPECT_GT(f["z_max"].get<double>(), 0);
  EXPECT_EQ(c.Post("/api/session?kind=model&ext=obj&view=sideways", obj, "application/octet-stream")
                ->status,
            400);
  EXPECT_EQ(
      c.Post("/api/session?kind=model&ext=obj&size=3", obj, "application/octet-stream")->status,
      400);
  EXPECT_EQ(
      c.Post("/api/session?kind=model&ext=obj", "v 1 2\n", "application/octet-stream")->status,
      400);
  // The temporary files are gone.
  for (const auto& entry :
       std::filesystem::directory_iterator(std::filesystem::temp_directory_path()))
    EXPECT_NE(entry.path().filename().string().rfind("basrelief-studio-", 0), 0u) << entry.path();
}

TEST(StudioServer, RefusesUploadsOverTheLimitWith413) {
  Studio studio({"--max-upload-mb", "1"});
  auto c = studio.client();
  const std::string huge(3 << 20, 'x');
  auto res = c.Post("/api/session", huge, "application/octet-stream");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 413);
  auto small = c.Post("/api/session", example(), "application/octet-stream");
  ASSERT_TRUE(small);
  EXPECT_EQ(small->status, 201);
  // Too many pixels for --max-pixels: refused from the header, before decoding.
  Studio tight({"--max-pixels", "1000"});
  auto c2 = tight.client();
  EXPECT_EQ(c2.Post("/api/session", example(), "application/octet-stream")->status, 400);
}

TEST(StudioServer, UnknownSessionsAre404) {
  Studio studio;
  auto c = studio.client();
  for (const char* path :
       {"/api/session/0123456789abcdef/figures", "/api/session/0123456789abcdef/mesh",
        "/api/session/0123456789abcdef/relief", "/api/session/xyz/figures",
        "/api/session/../figures", "/api/session//figures"})
    EXPECT_EQ(c.Get(path)->status, 404) << path;
  EXPECT_EQ(c.Post("/api/session/0123456789abcdef/stroke", "{}", "application/json")->status, 404);
  EXPECT_EQ(c.Delete("/api/session/0123456789abcdef")->status, 404);
  const json f = create(c);
  EXPECT_EQ(c.Delete(session_path(f, "").c_str())->status, 200);
  EXPECT_EQ(c.Get(session_path(f, "/figures").c_str())->status, 404);
  EXPECT_EQ(c.Delete(session_path(f, "").c_str())->status, 404);
  EXPECT_EQ(studio.stop(), 0);  // SIGTERM: a clean exit
}

// The command line's mesh for the arguments the studio states for its parameters.
std::string cli_mesh(const json& figures, const bt::TempDir& dir) {
  std::string args;
  for (const json& a : figures["cli"]) {
    std::string s = a.get<std::string>();
    if (s == "INPUT") s = BASRELIEF_EXAMPLE;
    if (s == "relief.stl") s = dir.file("cli.stl");
    args += " '" + s + "'";
  }
  const bt::CliRun run = bt::run_cli(BASRELIEF_CLI, args + " -q", dir);
  EXPECT_EQ(run.exit_code, 0) << run.err;
  return read_file(dir.file("cli.stl"));
}

TEST(StudioServer, DownloadsTheCommandLinesMesh) {
  Studio studio;
  auto c = studio.client();
  bt::TempDir dir;
  for (const json& params :
       {json::object(), json{{"mesh", "error"}, {"solid", true}, {"base", 2}, {"height_mm", 4}},
        json{{"mesh", "full"}, {"beta", 0.3}, {"delta", 8}, {"width_mm", 60}}}) {
    const json f = create(c, params);
    auto mesh = c.Get((session_path(f, "/mesh") + "?format=stl").c_str());
    ASSERT_EQ(mesh->status, 200);
    EXPECT_EQ(mesh->body, cli_mesh(f, dir)) << params.dump();
    // Changed in the session (set_options), still the command line's.
    auto changed = c.Post(session_path(f, "/params").c_str(), R"({"k": "1/2", "max_slope": 3})",
                          "application/json");
    ASSERT_EQ(changed->status, 200) << changed->body;
    auto mesh2 = c.Get((session_path(f, "/mesh") + "?format=stl").c_str());
    EXPECT_NE(mesh2->body, mesh->body);
    EXPECT_EQ(mesh2->body, cli_mesh(json::parse(changed->body), dir)) << params.dump();
    for (const char* format : {"ply", "obj", "3mf"})
      EXPECT_EQ(c.Get((session_path(f, "/mesh") + "?format=" + format).c_str())->status, 200);
    auto heightmap = c.Get(session_path(f, "/heightmap").c_str());
    EXPECT_EQ(heightmap->body.substr(1, 3), "PNG");
    auto normals = c.Get(session_path(f, "/normals").c_str());
    EXPECT_EQ(normals->body.substr(1, 3), "PNG");
  }
}

TEST(StudioServer, StrokesRaiseTheReliefAndUndoRestoresItExactly) {
  Studio studio;
  auto c = studio.client();
  // The full grid: an adaptive mesh keeps the triangles of the image it was built from until a
  // remesh, and those are large where the medallion is flat.
  const json f = create(c, {{"mesh", "full"}});
  const std::string before = c.Get(session_path(f, "/relief").c_str())->body;
  // A raise stroke across the medallion's middle (256 x 256).
  const json stroke = {
      {"brush", "raise"}, {"radius", 20}, {"strength", 0.4}, {"points", {{110, 128}, {146, 128}}}};
  auto res = c.Post(session_path(f, "/stroke").c_str(), stroke.dump(), "application/json");
  ASSERT_EQ(res->status, 200) << res->body;
  EXPECT_EQ(json::parse(res->body)["undo"], 1);
  EXPECT_FALSE(json::parse(res->body)["remeshed"].get<bool>());  // the kept mesh: a solve
  const std::string after = c.Get(session_path(f, "/relief").c_str())->body;
  ASSERT_EQ(after.size(), before.size());
  const std::vector<float> a = relief_vertices(before), b = relief_vertices(after);
  const double s = f["xy_scale"].get<double>(),
               range = f["z_max"].get<double>() - f["z_min"].get<double>();
  double rise = 0, far = 0;
  for (std::size_t v = 0; v < a.size() / 3; ++v) {
    const double col = a[3 * v] / s - 0.5, row = 256 - a[3 * v + 1] / s - 0.5;
    const double dx = std::max(0.0, std::abs(col - 128) - 18), dy = row - 128;
    const double d = std::hypot(dx, dy);
    const double dz = b[3 * v + 2] - a[3 * v + 2];
    if (d < 4) rise = std::max(rise, dz);
    if (d > 80) far = std::max(far, std::abs(dz));
  }
  // The bump is 0.4 * 20 = 8 px high; the pull toward delta (beta = 0.1 per px^2) keeps about a
  // sixth of a bump this wide (k^2 / (k^2 + beta) for its wavenumber k ~ 1/7 per px).
  EXPECT_GT(rise, 0.1 * 8 * f["z_scale"].get<double>());
  EXPECT_LT(far, 1e-6 * range);
  auto undone = c.Post(session_path(f, "/undo").c_str(), "", "application/json");
  ASSERT_EQ(undone->status, 200);
  EXPECT_EQ(c.Get(session_path(f, "/relief").c_str())->body, before);
  auto redone = c.Post(session_path(f, "/redo").c_str(), "", "application/json");
  ASSERT_EQ(redone->status, 200);
  EXPECT_EQ(c.Get(session_path(f, "/relief").c_str())->body, after);
  // Erase changes the mask (a remesh); restore paints the original back, and undo twice is the
  // first relief again.
  const json erase = {{"brush", "erase"}, {"radius", 30}, {"points", {{128, 128}}}};
  auto erased = c.Post(session_path(f, "/stroke").c_str(), erase.dump(), "application/json");
  ASSERT_EQ(erased->status, 200) << erased->body;
  EXPECT_TRUE(json::parse(erased->body)["remeshed"].get<bool>());
  ASSERT_EQ(c.Post(session_path(f, "/undo").c_str(), "", "application/json")->status, 200);
  ASSERT_EQ(c.Post(session_path(f, "/undo").c_str(), "", "application/json")->status, 200);
  EXPECT_EQ(c.Get(session_path(f, "/relief").c_str())->body, before);
}

TEST(StudioServer, FreesStaleSessionsAndBoundsTheirNumber) {
  Studio studio({"--idle-seconds", "1", "--max-sessions", "2"});
  auto c = studio.client();
  const json a = create(c), b = create(c);
  auto third = c.Post("/api/session", example(), "application/octet-stream");
  EXPECT_EQ(third->status, 503);
  std::this_thread::sleep_for(std::chrono::milliseconds(2600));
  EXPECT_EQ(c.Get(session_path(a, "/figures").c_str())->status, 404);
  EXPECT_EQ(c.Get(session_path(b, "/figures").c_str())->status, 404);
  EXPECT_EQ(json::parse(c.Get("/api/health")->body)["sessions"], 0);
  EXPECT_NO_THROW(create(c));
}

// 20 tabs at once for a bounded time: every request answered, the same input giving the same
// mesh in every session, and the server's memory back near where it started once they end.
TEST(StudioServer, TwentyConcurrentSessions) {
  const char* env = std::getenv("BASRELIEF_STUDIO_LOAD_SECONDS");
  const double seconds = env ? std::atof(env) : 20;
  Studio studio;
  {
    // Warm-up: the first session loads what every later one shares (code, OpenMP's threads).
    auto c = studio.client();
    const json f = create(c);
    c.Delete(session_path(f, "").c_str());
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const long start_rss = studio.rss();
  std::atomic<int> failures{0}, requests{0};
  std::atomic<long> peak{0};
  std::vector<std::string> first_meshes(20);
  // What failed, said once each (a status and body, or httplib's error), for whoever reads it.
  std::mutex said_mutex;
  std::set<std::string> said;
  const auto fail = [&](const std::string& what, const httplib::Result& res) {
    ++failures;
    const std::string text = what + ": " +
                             (res ? std::to_string(res->status) + " " + res->body.substr(0, 200)
                                  : "no response (" + httplib::to_string(res.error()) + ")");
    std::lock_guard<std::mutex> lock(said_mutex);
    if (said.insert(text).second) ADD_FAILURE() << text;
  };
  std::vector<std::thread> tabs;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  for (int t = 0; t < 20; ++t)
    tabs.emplace_back([&, t] {
      auto c = studio.client();
      try {
        const json f = create(c);
        first_meshes[static_cast<std::size_t>(t)] =
            c.Get((session_path(f, "/mesh") + "?format=stl").c_str())->body;
        for (int i = 0; std::chrono::steady_clock::now() < deadline; ++i) {
          const json stroke = {{"brush", i % 3 ? "raise" : "smooth"},
                               {"radius", 10 + t},
                               {"strength", 0.3},
                               {"points", {{60 + 5 * t, 60 + i % 100}, {120, 140}}}};
          const std::vector<std::pair<std::string, std::string>> posts = {
              {"/stroke", stroke.dump()},
              {"/params", json{{"delta", 10 + i % 7}}.dump()},
              {"/undo", ""}};
          for (const auto& [what, body] : posts) {
            auto res = c.Post(session_path(f, what).c_str(), body, "application/json");
            ++requests;
            if (!res || res->status != 200) fail(what, res);
          }
          auto relief = c.Get(session_path(f, "/relief").c_str());
          ++requests;
          if (!relief || relief->status != 200) fail("/relief", relief);
          long rss = studio.rss();
          for (long p = peak; rss > p && !peak.compare_exchange_weak(p, rss);) {
          }
        }
        if (c.Delete(session_path(f, "").c_str())->status != 200) ++failures;
      } catch (const std::exception& e) {
        ADD_FAILURE() << "tab " << t << ": " << e.what();
        ++failures;
      }
    });
  for (std::thread& t : tabs) t.join();
  EXPECT_EQ(failures, 0) << requests << " requests";
  for (std::size_t t = 0; t < first_meshes.size(); ++t)  // compared, not printed: megabytes
    EXPECT_TRUE(first_meshes[t] == first_meshes.front())
        << "tab " << t << "'s first mesh: " << first_meshes[t].size() << " bytes, tab 0's "
        << first_meshes.front().size();
  EXPECT_FALSE(first_meshes.front().empty());
  // The janitor trims the heap within half a second of the sessions ending.
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const long end_rss = studio.rss();
  std::printf(
      "studio load: %d requests in %.0f s; RSS %.0f MB at start, %.0f MB peak, %.0f MB "
      "after\n",
      requests.load(), seconds, start_rss / 1048576.0, peak / 1048576.0, end_rss / 1048576.0);
  EXPECT_GT(peak, start_rss);
#if defined(__SANITIZE_ADDRESS__)
  // AddressSanitizer keeps freed memory in quarantine by design (make sanitize: 491 MB after
  // against 155 MB at start): the memory check belongs to the release build.
  (void)end_rss;
#else
  EXPECT_LT(end_rss, start_rss + (32L << 20));
#endif
  EXPECT_EQ(json::parse(studio.client().Get("/api/health")->body)["sessions"], 0);
}

}  // namespace

// `basrelief studio` starts basrelief-studio from its own folder: without it, one line and exit
// 2, not a crash; bad options are refused by the launcher itself, before anything starts.
TEST(StudioServer, TheLauncherSaysWhenItsServerIsMissing) {
  bt::TempDir dir;
  const std::string alone = dir.file("basrelief");
  std::filesystem::copy_file(BASRELIEF_CLI, alone);
  std::filesystem::permissions(alone, std::filesystem::perms::owner_exec,
                               std::filesystem::perm_options::add);
  bt::TempDir logs;
  const bt::CliRun missing = bt::run_cli(alone, "studio --port 0", logs);
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.err.find("cannot start the studio's server " + dir.file("basrelief-studio")),
            std::string::npos)
      << missing.err;
  EXPECT_EQ(std::count(missing.err.begin(), missing.err.end(), '\n'), 1) << missing.err;
  const bt::CliRun bad_port = bt::run_cli(alone, "studio --port 70000", logs);
  EXPECT_EQ(bad_port.exit_code, 2);
  EXPECT_NE(bad_port.err.find("--port"), std::string::npos) << bad_port.err;
}

// A SIGTERM that lands between the server's bind and its listen loop used to be lost, and the
// server then served for ever (seen as a 180 s timeout of a test that only starts and stops
// it). Stopped right after starting, many times, it must exit 0 each time.
TEST(StudioServer, StopsWhenTerminatedRightAfterItStarts) {
  for (int i = 0; i < 30; ++i) {
    Studio studio;
    const auto start = std::chrono::steady_clock::now();
    EXPECT_EQ(studio.stop(), 0) << "run " << i;
    EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(20)) << "run " << i;
  }
}

// Twenty tabs opening at once overflowed httplib's listen backlog of 5, and a dropped
// connection reached its client as a failed read (StudioServer.TwentyConcurrentSessions, now
// and then). The listening socket's backlog is its Send-Q in `ss -ltn`.
TEST(StudioServer, ListensWithABacklogForABurstOfTabs) {
  if (std::system("command -v ss > /dev/null 2>&1") != 0) GTEST_SKIP() << "no ss (iproute2)";
  Studio studio;
  bt::TempDir dir;
  const std::string out = dir.file("ss.txt");
  ASSERT_EQ(
      std::system(("ss -ltnH 'sport = :" + std::to_string(studio.port()) + "' > " + out).c_str()),
      0);
  std::ifstream in(out);
  std::string state;
  long received = -1, backlog = -1;
  in >> state >> received >> backlog;
  EXPECT_EQ(state, "LISTEN");
  EXPECT_GE(backlog, 128) << "the listening socket's backlog";
}
