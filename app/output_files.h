#pragma once
// The files of one run as one transaction: each output is written to a staging file beside its
// target, and the staging files are renamed over their targets only once every output of the run
// has been written. A failure, SIGINT or SIGTERM removes the staging files; a run killed outright
// (SIGKILL) leaves them under a recognisable name that the next run into the same folder removes.
// The target "-" is standard output: held in memory and written there at commit, before the
// renames, so that stdout too gets all of a run's output or none of it.

#include <cstddef>
#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

namespace basrelief::cli {

class OutputFiles {
 public:
  /// `inputs`: files the run reads; no output may be one of them.
  explicit OutputFiles(std::vector<std::string> inputs);
  ~OutputFiles();  // removes what was staged and not committed
  OutputFiles(const OutputFiles&) = delete;
  OutputFiles& operator=(const OutputFiles&) = delete;

  /// Declares an output before any work is done.
  /// \throw InvalidInputError if it shares a path with another output or an input.
  void declare(const std::string& target, const std::string& what);

  /// The path to write a declared output to (a staging file in the target's folder).
  std::string stage(const std::string& target);

  /// Writes a declared output's staging file with `fill`. Returns the bytes written.
  /// \throw IOError if it cannot be written.
  std::size_t write(const std::string& target, const std::function<void(std::ostream&)>& fill);

  /// Removes what killed runs left in the folders of the declared outputs
  /// (remove_stale_staging_files). Returns how many files.
  int remove_stale() const;

  /// Renames every staged file over its target. \throw IOError if a rename fails (the rest are
  /// then removed, and the targets already renamed stay: rename is the one step that cannot be
  /// undone).
  void commit();

 private:
  struct Output {
    std::string target, what, staging, key;
    bool staged = false;
    bool to_stdout = false;
    std::string buffer;  // to_stdout: the bytes to write at commit
  };
  std::vector<std::string> input_keys_;
  std::vector<Output> outputs_;
  bool committed_ = false;
};

/// The target that means standard output.
inline bool is_stdout(const std::string& target) { return target == "-"; }

/// Removes SIGINT/SIGTERM-safe: registers the staging files of the current run so that the
/// signal handler can unlink them. Installed once by main().
void install_signal_cleanup();

/// Removes staging and temporary files that runs no longer alive left in `folder`: names
/// ".<file>.basrelief-<pid>.part" (this CLI's staging) and ".<file>.tmp<pid>-<n>" (the library's
/// atomic writes) whose process <pid> is gone. Returns how many were removed.
int remove_stale_staging_files(const std::string& folder);

}  // namespace basrelief::cli
