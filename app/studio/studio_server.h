#pragma once
// The studio's HTTP server: one page (static assets compiled into the binary) and a JSON/binary
// API over ReliefSessions, one per browser tab. Nothing the client sends is ever used as a path:
// static files come from a fixed in-memory table and uploads are decoded from memory.

#include <cstddef>
#include <functional>
#include <memory>
#include <string>

namespace basrelief::studio {

struct ServerOptions {
  std::string host = "127.0.0.1";  // loopback unless told otherwise
  int port = 8080;                 // 0 = any free port
  std::size_t max_sessions = 32;
  std::size_t max_upload_bytes = std::size_t{64} << 20;  // larger bodies get 413
  std::size_t max_pixels = std::size_t{1} << 22;         // 2048 x 2048
  // What the live sessions may hold together, estimated at kSessionBytesPerPixel a pixel; a
  // session that would exceed it is refused (503).
  std::size_t max_memory_bytes = std::size_t{4} << 30;
  double idle_seconds = 900;                       // sessions unused this long are freed
  std::size_t undo_bytes = std::size_t{64} << 20;  // per session: the oldest edits go first
  int threads = 24;                                // connections served at once
  // INPUT given on the command line: offered to the page at GET /api/input (read at start).
  std::string input;
};

// Measured peak of a 1024 x 1024 adaptive session (k = 5/9), rounded up: the figure the memory
// budget counts a session's pixels at.
inline constexpr std::size_t kSessionBytesPerPixel = 600;

class Server {
 public:
  explicit Server(ServerOptions options);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // Binds the socket (port 0: any free one) and returns the port.
  // \throw IOError if it cannot bind; InvalidInputError/IOError for a bad INPUT.
  int bind();
  // Serves until stop() (from another thread or a signal handler's thread).
  void run();
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace basrelief::studio
