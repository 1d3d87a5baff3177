// `basrelief studio [INPUT]`: the local editor's server (app/studio/): serves the page and the
// API until interrupted. The server is its own executable, `basrelief-studio`, so that the
// HTTP and TLS libraries load only when it runs; `basrelief studio` checks the options and
// starts it from its own folder with the same arguments.

#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <thread>

#include "basrelief/types.h"
#include "cli.h"
#include "studio/studio_server.h"  // the options; the server itself only in basrelief-studio

namespace basrelief::cli {

namespace {

struct StudioCommand {
  studio::ServerOptions server;
  double max_upload_mb = 64, max_memory_mb = 4096, undo_mb = 64;
};

}  // namespace

Command add_studio_command(CLI::App& app, char** argv) {
  auto cmd = std::make_shared<StudioCommand>();
  CLI::App* studio = app.add_subcommand(
      "studio", "Edit a normal image in the browser and watch the relief change live");
  studio->add_option("INPUT", cmd->server.input,
                     "Normal image or 3D model the page opens with (optional: the page loads "
                     "images, models and the example too)");
  studio->add_option("--port", cmd->server.port, "TCP port; 0 = any free one")
      ->check(CLI::Range(0, 65535))
      ->capture_default_str();
  studio
      ->add_option("--host", cmd->server.host,
                   "Address to listen on: loopback by default; anything else lets other "
                   "machines edit (there is no authentication)")
      ->capture_default_str();
  studio->add_option("--max-sessions", cmd->server.max_sessions, "Open tabs served at once")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  studio->add_option("--max-upload-mb", cmd->max_upload_mb, "Largest upload (larger: 413)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  studio
      ->add_option("--max-memory-mb", cmd->max_memory_mb,
                   "Memory the sessions may hold together (estimated; beyond: 503)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  studio->add_option("--max-pixels", cmd->server.max_pixels, "Refuse larger images")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  studio
      ->add_option("--idle-seconds", cmd->server.idle_seconds,
                   "Free a session unused for this long (a closed tab)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  studio->add_option("--undo-mb", cmd->undo_mb, "Undo history kept per session")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
#ifndef BASRELIEF_STUDIO_SERVER
  return {
      // cmd holds what the options are parsed into: it must outlive the parser.
      studio, [cmd, argv]() -> int {
        std::error_code error;
        const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", error);
        const std::string server = (self.parent_path() / "basrelief-studio").string();
        ::execv(server.c_str(), argv);
        throw IOError("cannot start the studio's server " + server + ": " + std::strerror(errno));
      }};
#else
  (void)argv;
  return {studio, [cmd] {
            studio::ServerOptions o = cmd->server;
            const auto mb = [](double v) { return static_cast<std::size_t>(v * (1 << 20)); };
            o.max_upload_bytes = mb(cmd->max_upload_mb);
            o.max_memory_bytes = mb(cmd->max_memory_mb);
            o.undo_bytes = mb(cmd->undo_mb);
            studio::Server server(o);
            const int port = server.bind();
            // SIGINT and SIGTERM stop the server from a thread of its own, so that sessions are
            // freed and the process exits 0.
            sigset_t signals;
            sigemptyset(&signals);
            sigaddset(&signals, SIGINT);
            sigaddset(&signals, SIGTERM);
            pthread_sigmask(SIG_BLOCK, &signals, nullptr);
            std::thread waiter([&] {
              int signal = 0;
              sigwait(&signals, &signal);
              server.stop();
            });
            const std::string shown =
                o.host.find(':') != std::string::npos ? "[" + o.host + "]" : o.host;
            std::printf("basrelief studio: open http://%s:%d/ (Ctrl-C stops)\n", shown.c_str(),
                        port);
            std::fflush(stdout);
            server.run();
            // Wake the waiter if the server stopped for another reason.
            pthread_kill(waiter.native_handle(), SIGTERM);
            waiter.join();
            return 0;
          }};
#endif
}

}  // namespace basrelief::cli
