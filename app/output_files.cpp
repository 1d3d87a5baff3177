#include "output_files.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <string_view>

#include "basrelief/export.h"
#include "basrelief/types.h"

namespace basrelief::cli {

namespace fs = std::filesystem;

namespace {

// The staging files a signal handler may unlink: fixed storage, since a handler may neither
// allocate nor lock. A run stages a handful of files.
constexpr int kMaxStaged = 64;
constexpr std::size_t kMaxPath = 4096;
char g_staged[kMaxStaged][kMaxPath];
volatile sig_atomic_t g_staged_count = 0;

void register_staged(const std::string& path) {
  if (g_staged_count >= kMaxStaged || path.size() >= kMaxPath) return;
  std::memcpy(g_staged[g_staged_count], path.c_str(), path.size() + 1);
  g_staged_count = g_staged_count + 1;
}

void unregister_all() { g_staged_count = 0; }

extern "C" void remove_staged_and_die(int signal) {
  for (int i = 0; i < g_staged_count; ++i) ::unlink(g_staged[i]);
  // The library's own temporary files (write_file_atomically) are removed by the next run.
  ::signal(signal, SIG_DFL);
  ::raise(signal);
}

// The same file whatever the spelling ("a/../b.stl", "./b.stl").
std::string key_of(const std::string& path) {
  std::error_code ec;
  const fs::path p = fs::weakly_canonical(fs::absolute(path, ec), ec);
  return ec ? fs::absolute(path).lexically_normal().string() : p.string();
}

bool process_alive(long pid) {
  if (pid <= 0) return true;  // unknown: leave it
  return ::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM;
}

}  // namespace

OutputFiles::OutputFiles(std::vector<std::string> inputs) {
  for (const std::string& input : inputs)
    if (!input.empty()) input_keys_.push_back(key_of(input));
}

OutputFiles::~OutputFiles() {
  if (committed_) return;
  std::error_code ec;
  for (const Output& o : outputs_)
    if (o.staged && !o.to_stdout) fs::remove(o.staging, ec);
  unregister_all();
}

void OutputFiles::declare(const std::string& target, const std::string& what) {
  if (is_stdout(target)) {
    for (const Output& o : outputs_)
      if (o.to_stdout)
        throw InvalidInputError("the " + what + " and the " + o.what +
                                " both go to standard output ('-'): only one output can");
    Output o;
    o.target = target;
    o.what = what;
    o.key = "-";
    o.to_stdout = true;
    outputs_.push_back(std::move(o));
    return;
  }
  const std::string key = key_of(target);
  for (const std::string& input : input_keys_)
    if (key == input)
      throw InvalidInputError("the " + what + " '" + target + "' would overwrite an input");
  for (const Output& o : outputs_)
    if (o.key == key)
      throw InvalidInputError("the " + what + " and the " + o.what + " are both '" + target +
                              "': give each output its own path");
  Output o;
  o.target = target;
  o.what = what;
  o.key = key;
  const fs::path p(target);
  const fs::path folder = p.has_parent_path() ? p.parent_path() : fs::path(".");
  // Built by appending: GCC 12 warns falsely (-Wrestrict) on "." + std::string.
  std::string name = ".";
  name += p.filename().string();
  name += ".basrelief-" + std::to_string(::getpid()) + ".part";
  o.staging = (folder / name).string();
  outputs_.push_back(std::move(o));
}

std::string OutputFiles::stage(const std::string& target) {
  const std::string key = key_of(target);
  for (Output& o : outputs_)
    if (o.key == key) {
      if (!o.staged) register_staged(o.staging);
      o.staged = true;
      return o.staging;
    }
  throw Error("internal: output '" + target + "' was not declared");
}

std::size_t OutputFiles::write(const std::string& target,
                               const std::function<void(std::ostream&)>& fill) {
  if (is_stdout(target)) {
    for (Output& o : outputs_)
      if (o.to_stdout) {
        std::ostringstream out(std::ios::binary);
        fill(out);
        o.buffer = std::move(out).str();
        o.staged = true;
        return o.buffer.size();
      }
    throw Error("internal: output '-' was not declared");
  }
  const std::string staging = stage(target);
  std::ofstream out(staging, std::ios::binary | std::ios::trunc);
  if (!out) throw IOError("cannot write '" + target + "': permission denied or invalid path");
  // The stream only says that it failed; errno says why (no space, file too large).
  errno = 0;
  auto failed = [&] {
    return IOError("cannot write '" + target + "': " +
                   (errno ? std::string(std::strerror(errno)) : std::string("write failed")));
  };
  try {
    fill(out);
    out.flush();
  } catch (const IOError&) {
    throw failed();
  }
  if (!out) throw failed();
  return static_cast<std::size_t>(out.tellp());
}

int OutputFiles::remove_stale() const {
  std::vector<std::string> folders;
  for (const Output& o : outputs_) {
    if (o.to_stdout) continue;
    const fs::path p(o.target);
    const std::string folder = p.has_parent_path() ? p.parent_path().string() : ".";
    if (std::find(folders.begin(), folders.end(), folder) == folders.end())
      folders.push_back(folder);
  }
  int removed = 0;
  for (const std::string& folder : folders) removed += remove_stale_staging_files(folder);
  return removed;
}

void OutputFiles::commit() {
  for (Output& o : outputs_) {
    if (!o.to_stdout || !o.staged) continue;
    errno = 0;
    if (std::fwrite(o.buffer.data(), 1, o.buffer.size(), stdout) != o.buffer.size() ||
        std::fflush(stdout) != 0)
      throw IOError("cannot write the " + o.what + " to standard output: " +
                    (errno ? std::string(std::strerror(errno)) : std::string("write failed")));
    o.staged = false;
    o.buffer.clear();
  }
  std::error_code ec;
  for (std::size_t i = 0; i < outputs_.size(); ++i) {
    Output& o = outputs_[i];
    if (!o.staged || o.to_stdout) continue;
    try {
      replace_file(o.staging, o.target);
    } catch (const IOError&) {  // "cannot write '<target>': <why>"
      for (std::size_t j = i; j < outputs_.size(); ++j)
        if (outputs_[j].staged && !outputs_[j].to_stdout) fs::remove(outputs_[j].staging, ec);
      committed_ = true;
      unregister_all();
      throw;
    }
    o.staged = false;
  }
  committed_ = true;
  unregister_all();
}

void install_signal_cleanup() {
  struct sigaction action {};
  action.sa_handler = remove_staged_and_die;
  sigemptyset(&action.sa_mask);
  for (int signal : {SIGINT, SIGTERM, SIGHUP}) ::sigaction(signal, &action, nullptr);
}

namespace {

std::size_t trailing_digits(std::string_view text) {
  std::size_t n = 0;
  while (n < text.size() && std::isdigit(static_cast<unsigned char>(text[text.size() - 1 - n])))
    ++n;
  return n;
}

// The pid in a staging file's name, ".<file>.basrelief-<pid>.part" or ".<file>.tmp<pid>-<n>"
// (<file> not empty), or 0. By hand: compiling the two std::regex this was cost every run
// 0.9 M instructions, more than the rest of the clean-up.
long staging_pid(std::string_view name) {
  const auto pid_before = [&](std::string_view rest, std::string_view marker) -> long {
    const std::size_t digits = trailing_digits(rest);
    if (digits == 0 || digits > 9) return 0;
    const std::string_view head = rest.substr(0, rest.size() - digits);
    if (!head.ends_with(marker) || head.size() < marker.size() + 2) return 0;
    return std::stol(std::string(rest.substr(head.size())));
  };
  if (!name.starts_with('.')) return 0;
  if (name.ends_with(".part")) return pid_before(name.substr(0, name.size() - 5), ".basrelief-");
  const std::size_t n = trailing_digits(name);
  if (n == 0 || n >= name.size() || name[name.size() - n - 1] != '-') return 0;
  return pid_before(name.substr(0, name.size() - n - 1), ".tmp");
}

}  // namespace

int remove_stale_staging_files(const std::string& folder) {
  std::error_code ec;
  int removed = 0;
  for (fs::directory_iterator it(folder.empty() ? "." : folder, ec), end; !ec && it != end;
       it.increment(ec)) {
    const long pid = staging_pid(it->path().filename().string());
    if (pid == 0 || process_alive(pid) || !it->is_regular_file(ec)) continue;
    if (fs::remove(it->path(), ec)) ++removed;
  }
  return removed;
}

}  // namespace basrelief::cli
