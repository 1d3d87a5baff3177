#include "studio_server.h"

#include <malloc.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <sstream>
#include <thread>

#include "basrelief/edit.h"
#include "basrelief/export.h"
#include "basrelief/io.h"
#include "basrelief/pipeline.h"
#include "basrelief/render.h"
#include "cli.h"
#include "studio_assets.h"
#include "studio_params.h"

// After Eigen (through the library's headers): a system header httplib pulls in defines a macro
// that breaks Eigen's product kernels when it comes first.
#include <httplib.h>

namespace basrelief::studio {

namespace {

// httplib listens with a backlog of 5 (CPPHTTPLIB_LISTEN_BACKLOG, fixed when Debian built its
// shared library). Twenty tabs opening at once overflowed it (TcpExtListenOverflows rose by
// about 20 in the load test), and a connection dropped there reached its client as a failed
// read ("create: no answer (Read)"). listen() again on the bound socket sets a larger one.
class HttpServer : public httplib::Server {
 public:
  void widen_backlog() {
    if (svr_sock_ != INVALID_SOCKET) ::listen(svr_sock_, SOMAXCONN);
  }
};

}  // namespace

namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

// An HTTP answer other than 200, thrown by the handlers and turned into a JSON body.
// A std::exception, since httplib hands only those to the exception handler.
struct HttpError : std::runtime_error {
  HttpError(int status_, const std::string& message_, std::string parameter_)
      : std::runtime_error(message_),
        status(status_),
        message(message_),
        parameter(std::move(parameter_)) {}
  int status;
  std::string message;
  std::string parameter;
};

// One stroke's pixels before and after, within the box it touched: enough to undo and redo it
// exactly without keeping whole images.
struct Edit {
  PixelBox box;
  std::vector<Eigen::Vector3f> normals_before, normals_after;
  std::vector<std::uint8_t> mask_before, mask_after;
  [[nodiscard]] std::size_t bytes() const {
    return (normals_before.size() + normals_after.size()) * sizeof(Eigen::Vector3f) +
           mask_before.size() + mask_after.size();
  }
};

struct Entry {
  std::mutex mutex;  // held by every request on this session (a ReliefSession is not shared)
  std::optional<ReliefSession> session;
  NormalImage original;  // as uploaded: what Restore paints back
  StudioParams params;
  std::deque<Edit> undo, redo;
  std::size_t undo_bytes = 0;
  std::size_t budget_bytes = 0;  // counted against ServerOptions::max_memory_bytes
  std::atomic<Clock::rep> last_used{0};
  // The relief's triangles as the page last got them, and a counter of their changes: while it
  // stays, the page fetches only the heights (GET relief?z=1).
  Triangles triangles;
  std::uint64_t topology = 0;
  PixelBox changed;  // the last edit's pixels (undo, redo, stroke): the page redraws only those
  void note_topology() {
    const Triangles& t = session->level().relief.triangles;
    if (t.rows() != triangles.rows() || t != triangles) {
      triangles = t;
      ++topology;
    }
  }
  void touch() { last_used = Clock::now().time_since_epoch().count(); }
};

std::string new_id() {
  static std::mutex mutex;
  static std::mt19937_64 random{std::random_device{}()};
  std::lock_guard<std::mutex> lock(mutex);
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(random()));
  return text;
}

json parse_json(const std::string& body) {
  json j = json::parse(body, nullptr, false);
  if (j.is_discarded()) throw HttpError{400, "the request body is not valid JSON", ""};
  return j;
}

void copy_box(const NormalImage& image, const PixelBox& box, std::vector<Eigen::Vector3f>& normals,
              std::vector<std::uint8_t>& mask) {
  normals.clear();
  mask.clear();
  for (int r = box.row0; r < box.row1; ++r)
    for (int c = box.col0; c < box.col1; ++c) {
      normals.push_back(image.normals[image.index(c, r)]);
      mask.push_back(image.foreground[image.index(c, r)]);
    }
}

void paste_box(NormalImage& image, const PixelBox& box, const std::vector<Eigen::Vector3f>& normals,
               const std::vector<std::uint8_t>& mask) {
  std::size_t k = 0;
  for (int r = box.row0; r < box.row1; ++r)
    for (int c = box.col0; c < box.col1; ++c, ++k) {
      image.normals[image.index(c, r)] = normals[k];
      image.foreground[image.index(c, r)] = mask[k];
    }
}

// The relief for the page's view: "BRR1", vertex and triangle counts (uint32), the vertices
// (float32 x, y, z in output units) and the triangles (uint32), little-endian as x86 and every
// browser's typed arrays are.
std::string relief_binary(const ReliefMesh& mesh) {
  const auto nv = static_cast<std::uint32_t>(mesh.vertices.rows());
  const auto nf = static_cast<std::uint32_t>(mesh.triangles.rows());
  std::string out(12 + 12 * std::size_t{nv} + 12 * std::size_t{nf}, '\0');
  char* p = out.data();
  std::memcpy(p, "BRR1", 4);
  std::memcpy(p + 4, &nv, 4);
  std::memcpy(p + 8, &nf, 4);
  p += 12;
  for (std::uint32_t v = 0; v < nv; ++v)
    for (int a = 0; a < 3; ++a, p += 4) {
      const auto x = static_cast<float>(mesh.vertices(v, a));
      std::memcpy(p, &x, 4);
    }
  for (std::uint32_t f = 0; f < nf; ++f)
    for (int a = 0; a < 3; ++a, p += 4) {
      const auto i = static_cast<std::uint32_t>(mesh.triangles(f, a));
      std::memcpy(p, &i, 4);
    }
  return out;
}

// The normal image as the page draws it: RGBA bytes, (n + 1) / 2 in the colour channels and the
// mask in alpha.
std::string image_rgba(const NormalImage& image, const PixelBox& box) {
  std::string out(static_cast<std::size_t>(box.col1 - box.col0) *
                      static_cast<std::size_t>(box.row1 - box.row0) * 4,
                  '\0');
  std::size_t k = 0;
  for (int r = box.row0; r < box.row1; ++r)
    for (int c = box.col0; c < box.col1; ++c, k += 4) {
      const std::size_t i = image.index(c, r);
      const Eigen::Vector3f& n = image.normals[i];
      for (int a = 0; a < 3; ++a)
        out[k + a] = static_cast<char>(
            static_cast<unsigned char>(std::lround(std::clamp(0.5f * (n[a] + 1), 0.f, 1.f) * 255)));
      out[k + 3] = static_cast<char>(image.foreground[i] ? 255 : 0);
    }
  return out;
}

// "c0,r0,c1,r1" within the image, or the whole image.
PixelBox parse_box(const std::string& text, const NormalImage& image) {
  PixelBox whole{0, 0, image.width, image.height};
  if (text.empty()) return whole;
  PixelBox b;
  if (std::sscanf(text.c_str(), "%d,%d,%d,%d", &b.col0, &b.row0, &b.col1, &b.row1) != 4 ||
      b.col0 < 0 || b.row0 < 0 || b.col1 > image.width || b.row1 > image.height || b.empty())
    throw HttpError{400, "box must be c0,r0,c1,r1 within the image", "box"};
  return b;
}

// Heights only: "BRZ1", the vertex count (uint32), 0, then each vertex's z (float32).
std::string relief_heights(const ReliefMesh& mesh) {
  const auto nv = static_cast<std::uint32_t>(mesh.vertices.rows());
  std::string out(12 + 4 * std::size_t{nv}, '\0');
  std::memcpy(out.data(), "BRZ1", 4);
  std::memcpy(out.data() + 4, &nv, 4);
  for (std::uint32_t v = 0; v < nv; ++v) {
    const auto z = static_cast<float>(mesh.vertices(v, 2));
    std::memcpy(out.data() + 12 + 4 * std::size_t{v}, &z, 4);
  }
  return out;
}

json appearance_json(const AppearanceError& a) {
  return {{"mean_deg", a.mean}, {"median_deg", a.median}, {"p95_deg", a.p95},
          {"max_deg", a.max},   {"rms_deg", a.rms},       {"pixels", a.pixels}};
}

json figures(Entry& e) {
  e.note_topology();
  const ReliefSession& s = *e.session;
  const ReliefLevel& level = s.level();
  const auto facets = static_cast<std::size_t>(level.relief.triangles.rows());
  json f = {{"width", s.image().width},
            {"height", s.image().height},
            {"facets", facets},
            {"vertices", level.relief.vertices.rows()},
            {"surface_facets", level.stats.facets},
            {"facet_ratio", level.stats.facet_ratio},
            {"stl_bytes", 84 + 50 * facets},  // binary STL: header, count, 50 bytes a facet
            {"seconds", s.last_update().seconds},
            {"remeshed", s.last_update().remeshed},
            {"refactored", s.last_update().refactored},
            {"units", level.units},
            {"xy_scale", level.xy_scale},
            {"z_scale", level.z_scale},
            {"z_min", level.z_min},
            {"z_max", level.z_max},
            {"topology", e.topology},
            {"box", {e.changed.col0, e.changed.row0, e.changed.col1, e.changed.row1}},
            {"undo", e.undo.size()},
            {"redo", e.redo.size()},
            {"params", to_json(e.params)},
            {"warnings", level.warnings}};
  json stages = json::array();
  for (const auto& [stage, seconds] : level.seconds) {
    stages.push_back({stage, seconds});
    if (stage.rfind("solve", 0) == 0) f["solve_seconds"] = seconds;
  }
  f["stages"] = stages;
  json args = json::array({"relief", "INPUT", "-o", "relief.stl"});
  for (const std::string& a : cli_arguments(e.params)) args.push_back(a);
  f["cli"] = args;
  if (level.error_mesh.height_range_px > 0) {
    f["max_error"] = level.error_mesh.max_error_px * level.z_scale;
    f["max_error_fraction"] = level.error_mesh.max_error_px / level.error_mesh.height_range_px;
  } else if (level.error_vs_full) {
    f["max_error"] =
        level.error_vs_full->max * level.error_vs_full->reference_range * level.z_scale;
    f["max_error_fraction"] = level.error_vs_full->max;
  }
  if (level.appearance) f["appearance"] = appearance_json(*level.appearance);
  return f;
}

// A model upload is read from a file the server names itself (the mesh reader takes a path):
// a fresh temporary file with an extension from a fixed list, removed once read.
ReliefMesh read_model_bytes(const std::string& bytes, const std::string& ext) {
  static const char* known[] = {"obj", "ply", "stl", "off", "glb"};
  if (std::find_if(std::begin(known), std::end(known), [&](const char* k) { return ext == k; }) ==
      std::end(known))
    throw HttpError{400, "a model must be obj, ply, stl, off or glb, not '" + ext + "'", "ext"};
  std::string path = (std::filesystem::temp_directory_path() / "basrelief-studio-XXXXXX").string();
  path += "." + ext;
  std::vector<char> name(path.begin(), path.end());
  name.push_back('\0');
  const int fd = ::mkstemps(name.data(), static_cast<int>(ext.size() + 1));
  if (fd < 0) throw IOError("cannot create a temporary file for the model");
  const std::string file(name.data());
  struct Remove {
    std::string file;
    ~Remove() { std::remove(file.c_str()); }
  } remove{file};
  const bool written =
      ::write(fd, bytes.data(), bytes.size()) == static_cast<ssize_t>(bytes.size());
  ::close(fd);
  if (!written) throw IOError("cannot write the model to a temporary file");
  return read_mesh(file);
}

}  // namespace

struct Server::Impl {
  ServerOptions options;
  HttpServer http;
  std::mutex mutex;  // guards sessions, pending and used_bytes
  std::map<std::string, std::shared_ptr<Entry>> sessions;
  std::size_t pending = 0;     // sessions being built (counted against max_sessions)
  std::size_t used_bytes = 0;  // budget of live and pending sessions
  std::string input_bytes;     // INPUT, as an image file's bytes
  std::thread janitor;
  std::mutex janitor_mutex;
  std::condition_variable janitor_wake;
  bool stopping = false;
  bool listening = false;                    // run() got past its check of `stopping`
  std::atomic<bool> listen_returned{false};  // ... and httplib's listen has returned
  std::atomic<bool> freed{false};            // a session ended since the heap was last trimmed

  explicit Impl(ServerOptions o) : options(std::move(o)) {}

  std::shared_ptr<Entry> find(const std::string& id) {
    std::lock_guard<std::mutex> lock(mutex);
    const auto it = sessions.find(id);
    if (it == sessions.end()) throw HttpError{404, "no session '" + id + "'", ""};
    it->second->touch();
    return it->second;
  }

  void release(const std::shared_ptr<Entry>& e) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      used_bytes -= std::min(used_bytes, e->budget_bytes);
    }
    freed = true;
  }

  // Frees sessions unused for idle_seconds, and gives freed memory back to the system (the
  // studio runs for hours; a session's arrays are large and come and go).
  void sweep() {
    std::vector<std::shared_ptr<Entry>> stale;
    {
      std::lock_guard<std::mutex> lock(mutex);
      const auto now = Clock::now().time_since_epoch().count();
      const auto idle = std::chrono::duration_cast<Clock::duration>(
                            std::chrono::duration<double>(options.idle_seconds))
                            .count();
      for (auto it = sessions.begin(); it != sessions.end();) {
        if (now - it->second->last_used > idle) {
          stale.push_back(it->second);
          it = sessions.erase(it);
        } else {
          ++it;
        }
      }
    }
    for (const auto& e : stale) release(e);
    stale.clear();
    if (freed.exchange(false)) ::malloc_trim(0);
  }

  NormalImage decode_upload(const httplib::Request& req) {
    if (req.body.empty()) throw HttpError{400, "the request body holds no image", ""};
    const std::string kind = req.has_param("kind") ? req.get_param_value("kind") : "image";
    LoadOptions load;
    load.max_pixels = options.max_pixels;
    if (kind == "image") {
      return decode_normal_image(reinterpret_cast<const std::uint8_t*>(req.body.data()),
                                 req.body.size(), load);
    }
    if (kind != "model") throw HttpError{400, "kind must be image or model", "kind"};
    cli::ViewOptions view;
    view.size = 512;
    if (req.has_param("size")) {
      try {
        view.size = std::stoi(req.get_param_value("size"));
      } catch (const std::exception&) {
        throw HttpError{400, "size must be a number of pixels", "size"};
      }
    }
    if (view.size < 16 || static_cast<std::size_t>(view.size) * view.size > options.max_pixels)
      throw HttpError{400, "size must be at least 16 and within the pixel limit", "size"};
    if (req.has_param("view")) view.view = req.get_param_value("view");
    if (req.has_param("azimuth") || req.has_param("elevation")) {
      try {
        view.azimuth = std::stod(req.has_param("azimuth") ? req.get_param_value("azimuth") : "0");
        view.elevation =
            std::stod(req.has_param("elevation") ? req.get_param_value("elevation") : "0");
      } catch (const std::exception&) {
        throw HttpError{400, "azimuth and elevation are degrees", "azimuth"};
      }
    }
    const std::string ext = req.has_param("ext") ? req.get_param_value("ext") : "";
    const RenderedModel rendered =
        render_model(read_model_bytes(req.body, ext), cli::render_options(view));
    return rendered.image;
  }

  json create(const httplib::Request& req) {
    StudioParams params;
    if (req.has_param("params")) params = parse_params(parse_json(req.get_param_value("params")));
    NormalImage image = decode_upload(req);
    const std::size_t budget = image.pixel_count() * kSessionBytesPerPixel;
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (sessions.size() + pending >= options.max_sessions)
        throw HttpError{503,
                        "too many sessions (" + std::to_string(options.max_sessions) +
                            "): close a tab or wait for idle ones to be freed",
                        ""};
      if (used_bytes + budget > options.max_memory_bytes)
        throw HttpError{503,
                        "the sessions' memory budget is spent: close a tab or load a smaller "
                        "image",
                        ""};
      ++pending;
      used_bytes += budget;
    }
    auto entry = std::make_shared<Entry>();
    entry->budget_bytes = budget;
    try {
      entry->params = params;
      entry->original = image;
      entry->session.emplace(std::move(image), relief_options(params));
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex);
      --pending;
      used_bytes -= budget;
      throw;
    }
    entry->touch();
    std::string id;
    {
      std::lock_guard<std::mutex> lock(mutex);
      --pending;
      do id = new_id();
      while (sessions.count(id));
      sessions[id] = entry;
    }
    json f = figures(*entry);
    f["id"] = id;
    return f;
  }

  // Applies an edit's "after" (redo) or "before" (undo) to the session's image.
  static void apply_edit(Entry& e, const Edit& edit, bool after) {
    NormalImage image = e.session->image();
    paste_box(image, edit.box, after ? edit.normals_after : edit.normals_before,
              after ? edit.mask_after : edit.mask_before);
    e.session->set_image(std::move(image));
  }

  json stroke(Entry& e, const json& body) {
    const Stroke s = parse_stroke(body);
    NormalImage image = e.session->image();
    Edit edit;
    const PixelBox box = apply_stroke(image, s, &e.original);
    e.changed = box;
    if (box.empty()) return figures(e);
    edit.box = box;
    copy_box(e.session->image(), box, edit.normals_before, edit.mask_before);
    copy_box(image, box, edit.normals_after, edit.mask_after);
    e.session->set_image(std::move(image));
    e.redo.clear();
    e.undo_bytes += edit.bytes();
    e.undo.push_back(std::move(edit));
    // The oldest edits go first; the last one always stays.
    while (e.undo_bytes > options.undo_bytes && e.undo.size() > 1) {
      e.undo_bytes -= e.undo.front().bytes();
      e.undo.pop_front();
    }
    return figures(e);
  }

  json undo(Entry& e, bool redo) {
    std::deque<Edit>& from = redo ? e.redo : e.undo;
    std::deque<Edit>& to = redo ? e.undo : e.redo;
    if (from.empty()) throw HttpError{409, redo ? "nothing to redo" : "nothing to undo", ""};
    apply_edit(e, from.back(), redo);
    e.changed = from.back().box;
    if (redo)
      e.undo_bytes += from.back().bytes();
    else
      e.undo_bytes -= from.back().bytes();
    to.push_back(std::move(from.back()));
    from.pop_back();
    return figures(e);
  }

  // Runs a session request under the session's lock.
  template <class Work>
  void with_session(const httplib::Request& req, httplib::Response& res, Work&& work) {
    const std::shared_ptr<Entry> e = find(req.matches[1]);
    std::lock_guard<std::mutex> lock(e->mutex);
    work(*e, res);
    e->touch();
  }

  void routes() {
    using Req = httplib::Request;
    using Res = httplib::Response;
    const std::string session = R"(/api/session/([0-9a-f]{16}))";
    http.Get("/api/health", [this](const Req&, Res& res) {
      std::lock_guard<std::mutex> lock(mutex);
      res.set_content(json{{"sessions", sessions.size()}, {"used_bytes", used_bytes}}.dump(),
                      "application/json");
    });
    http.Get("/api/input", [this](const Req&, Res& res) {
      if (input_bytes.empty()) throw HttpError{404, "the studio was started without INPUT", ""};
      res.set_content(input_bytes, "application/octet-stream");
    });
    http.Post("/api/session", [this](const Req& req, Res& res) {
      res.status = 201;
      res.set_content(create(req).dump(), "application/json");
    });
    http.Get(session + "/figures", [this](const Req& req, Res& res) {
      with_session(req, res,
                   [](Entry& e, Res& r) { r.set_content(figures(e).dump(), "application/json"); });
    });
    http.Post(session + "/params", [this](const Req& req, Res& res) {
      const json body = parse_json(req.body);
      with_session(req, res, [&](Entry& e, Res& r) {
        const StudioParams p = parse_params(body, e.params);
        e.session->set_options(relief_options(p));
        e.params = p;
        e.changed = {};
        r.set_content(figures(e).dump(), "application/json");
      });
    });
    http.Post(session + "/stroke", [this](const Req& req, Res& res) {
      const json body = parse_json(req.body);
      with_session(req, res, [&](Entry& e, Res& r) {
        r.set_content(stroke(e, body).dump(), "application/json");
      });
    });
    http.Post(session + "/undo", [this](const Req& req, Res& res) {
      with_session(req, res, [&](Entry& e, Res& r) {
        r.set_content(undo(e, false).dump(), "application/json");
      });
    });
    http.Post(session + "/redo", [this](const Req& req, Res& res) {
      with_session(req, res, [&](Entry& e, Res& r) {
        r.set_content(undo(e, true).dump(), "application/json");
      });
    });
    http.Post(session + "/remesh", [this](const Req& req, Res& res) {
      with_session(req, res, [&](Entry& e, Res& r) {
        e.session->remesh();
        r.set_content(figures(e).dump(), "application/json");
      });
    });
    http.Get(session + "/relief", [this](const Req& req, Res& res) {
      with_session(req, res, [&](Entry& e, Res& r) {
        const ReliefMesh& relief = e.session->level().relief;
        r.set_content(req.has_param("z") ? relief_heights(relief) : relief_binary(relief),
                      "application/octet-stream");
      });
    });
    http.Get(session + "/image", [this](const Req& req, Res& res) {
      with_session(req, res, [&](Entry& e, Res& r) {
        const NormalImage& image = e.session->image();
        r.set_content(
            image_rgba(image,
                       parse_box(req.has_param("box") ? req.get_param_value("box") : "", image)),
            "application/octet-stream");
      });
    });
    // The appearance error per pixel (float32 degrees, NaN where not measured), its figures in
    // the X-Basrelief-Appearance header.
    http.Get(session + "/appearance", [this](const Req& req, Res& res) {
      with_session(req, res, [&](Entry& e, Res& r) {
        const ReliefLevel& level = e.session->level();
        const AppearanceError a =
            appearance_error(lift(level.planar, level.heights), e.session->image());
        r.set_content(std::string(reinterpret_cast<const char*>(a.degrees.data()),
                                  a.degrees.size() * sizeof(float)),
                      "application/octet-stream");
        r.set_header("X-Basrelief-Appearance", appearance_json(a).dump());
      });
    });
    // Downloads: the library's writers, as the command line calls them.
    http.Get(session + "/mesh", [this](const Req& req, Res& res) {
      const std::string format = req.has_param("format") ? req.get_param_value("format") : "stl";
      const std::map<std::string, MeshFormat> formats = {{"stl", MeshFormat::Stl},
                                                         {"ply", MeshFormat::Ply},
                                                         {"obj", MeshFormat::Obj},
                                                         {"3mf", MeshFormat::ThreeMf}};
      const auto it = formats.find(format);
      if (it == formats.end())
        throw HttpError{400, "format must be stl, ply, obj or 3mf", "format"};
      with_session(req, res, [&](Entry& e, Res& r) {
        std::ostringstream out(std::ios::binary);
        write_mesh(out, e.session->level().relief, it->second);
        r.set_content(std::move(out).str(), "application/octet-stream");
        r.set_header("Content-Disposition", "attachment; filename=\"relief." + format + "\"");
      });
    });
    http.Get(session + "/heightmap", [this](const Req& req, Res& res) {
      with_session(req, res, [&](Entry& e, Res& r) {
        std::ostringstream out(std::ios::binary);
        write_heightmap(out, e.session->level(), e.session->image().width,
                        e.session->image().height);
        r.set_content(std::move(out).str(), "image/png");
        r.set_header("Content-Disposition", "attachment; filename=\"relief-heightmap.png\"");
      });
    });
    http.Get(session + "/normals", [this](const Req& req, Res& res) {
      with_session(req, res, [&](Entry& e, Res& r) {
        std::ostringstream out(std::ios::binary);
        save_normal_image(out, e.session->image(), ImageFormat::Png, 16);
        r.set_content(std::move(out).str(), "image/png");
        r.set_header("Content-Disposition", "attachment; filename=\"normals-edited.png\"");
      });
    });
    http.Delete(session, [this](const Req& req, Res& res) {
      std::shared_ptr<Entry> e;
      {
        std::lock_guard<std::mutex> lock(mutex);
        const auto it = sessions.find(req.matches[1]);
        if (it == sessions.end())
          throw HttpError{404, "no session '" + req.matches[1].str() + "'", ""};
        e = it->second;
        sessions.erase(it);
      }
      release(e);
      res.set_content(R"({"deleted":true})", "application/json");
    });
    // Static files: the fixed table, nothing else (registered last: routes match in order).
    http.Get(R"(/.*)", [](const Req& req, Res& res) {
      for (const Asset& a : assets())
        if (a.path == req.path) {
          res.set_content(a.body.data(), a.body.size(), std::string(a.type).c_str());
          res.set_header("Cache-Control", "no-cache");
          return;
        }
      throw HttpError{404, "not found", ""};
    });
    // Any other method or path (POST /x, /api/session/<not an id>): httplib's 404.

    http.set_exception_handler([](const Req&, Res& res, std::exception_ptr ep) {
      json body;
      try {
        std::rethrow_exception(ep);
      } catch (const HttpError& e) {
        res.status = e.status;
        body = {{"error", e.message}};
        if (!e.parameter.empty()) body["parameter"] = e.parameter;
      } catch (const InvalidInputError& e) {
        res.status = 400;
        body = {{"error", e.what()}};
        if (!e.parameter().empty()) body["parameter"] = e.parameter();
      } catch (const IOError& e) {
        res.status = 400;  // an upload that does not decode
        body = {{"error", e.what()}};
      } catch (const SolverError& e) {
        res.status = 422;
        body = {{"error", e.what()}};
      } catch (const std::bad_alloc&) {
        res.status = 503;
        body = {{"error", "out of memory"}};
      } catch (const std::exception& e) {
        res.status = 500;
        body = {{"error", std::string("internal error: ") + e.what()}};
      } catch (...) {
        res.status = 500;
        body = {{"error", "internal error"}};
      }
      res.set_content(body.dump(), "application/json");
    });
    http.set_error_handler([](const Req&, Res& res) {
      if (!res.body.empty()) return;
      const char* message = res.status == 413   ? "the upload is larger than the studio's limit"
                            : res.status == 404 ? "not found"
                            : res.status == 400 ? "bad request"
                                                : "error";
      res.set_content(json{{"error", message}}.dump(), "application/json");
    });
  }
};

Server::Server(ServerOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {
  Impl& m = *impl_;
  const int threads = std::max(2, m.options.threads);
  m.http.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  m.http.set_payload_max_length(m.options.max_upload_bytes);
  // A loaded machine can stall a client for seconds between requests or while it reads a large
  // mesh: httplib's 5 s read and write timeouts would drop such connections mid-answer.
  m.http.set_keep_alive_timeout(30);
  m.http.set_keep_alive_max_count(1000);
  m.http.set_read_timeout(30);
  m.http.set_write_timeout(30);
  m.routes();
  if (!m.options.input.empty()) {
    const std::string& path = m.options.input;
    if (is_model_path(path)) {
      // A model is rendered once from the front, and offered as its normal image.
      cli::ViewOptions view;
      view.size = 1024;
      std::ostringstream out(std::ios::binary);
      save_normal_image(out, render_model(read_mesh(path), cli::render_options(view)).image,
                        ImageFormat::Png, 16);
      m.input_bytes = std::move(out).str();
    } else {
      std::ifstream in(path, std::ios::binary);
      if (!in) throw IOError("cannot read '" + path + "'");
      std::ostringstream bytes;
      bytes << in.rdbuf();
      m.input_bytes = std::move(bytes).str();
      LoadOptions load;
      load.max_pixels = m.options.max_pixels;
      decode_normal_image(reinterpret_cast<const std::uint8_t*>(m.input_bytes.data()),
                          m.input_bytes.size(), load);  // refused now rather than in the page
    }
  }
}

Server::~Server() {
  stop();
  if (impl_->janitor.joinable()) impl_->janitor.join();
}

int Server::bind() {
  Impl& m = *impl_;
  const int port = m.options.port == 0 ? m.http.bind_to_any_port(m.options.host)
                   : m.http.bind_to_port(m.options.host, m.options.port) ? m.options.port
                                                                         : -1;
  if (port < 0)
    throw IOError("cannot listen on " + m.options.host + ":" + std::to_string(m.options.port));
  m.http.widen_backlog();
  return port;
}

void Server::run() {
  Impl& m = *impl_;
  m.janitor = std::thread([&m] {
    std::unique_lock<std::mutex> lock(m.janitor_mutex);
    while (!m.stopping) {
      m.janitor_wake.wait_for(lock, std::chrono::milliseconds(500));
      lock.unlock();
      m.sweep();
      lock.lock();
    }
  });
  {
    std::lock_guard<std::mutex> lock(m.janitor_mutex);
    if (m.stopping) return;  // stopped before it started: a SIGTERM right after bind()
    m.listening = true;
  }
  m.http.listen_after_bind();
  m.listen_returned = true;
}

void Server::stop() {
  Impl& m = *impl_;
  bool listening = false;
  {
    std::lock_guard<std::mutex> lock(m.janitor_mutex);
    m.stopping = true;
    listening = m.listening;
  }
  m.janitor_wake.notify_all();
  // httplib's stop() does nothing until its listen loop runs, and the loop would then run for
  // ever: when run() is about to listen, wait until it does (or has already given up).
  if (listening)
    while (!m.http.is_running() && !m.listen_returned)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
  m.http.stop();
}

}  // namespace basrelief::studio
