#include "core/atomic_file.h"

#include <fcntl.h>
#include <linux/fs.h>
#include <stdio.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <filesystem>
#include <fstream>

#include "basrelief/export.h"
#include "basrelief/types.h"

namespace basrelief::detail {

namespace fs = std::filesystem;

std::string lower_extension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

void write_file_atomically(const std::string& path,
                           const std::function<void(std::ostream&)>& write) {
  const fs::path target(path);
  const fs::path folder = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(folder, ec))
    throw IOError("cannot write '" + path + "': folder '" + folder.string() + "' does not exist");
  static std::atomic<int> counter{0};
  // Built by appending: GCC 12 warns falsely (-Wrestrict) on "." + std::string.
  std::string name = ".";
  name += target.filename().string();
  name += ".tmp" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
  const fs::path temp = folder / name;
  try {
    {
      std::ofstream out(temp, std::ios::binary | std::ios::trunc);
      if (!out) throw IOError("cannot write '" + path + "': permission denied or invalid path");
      write(out);
      out.flush();
      if (!out) throw IOError("cannot write '" + path + "': write failed (disk full?)");
    }
    replace_file(temp.string(), path);
  } catch (...) {
    fs::remove(temp, ec);
    throw;
  }
}

}  // namespace basrelief::detail

namespace basrelief {

void replace_file(const std::string& from, const std::string& to) {
  // Only over a regular file: exchanged with a folder, `from` would take the folder's place.
  struct stat existing {};
  if (::lstat(to.c_str(), &existing) == 0 && S_ISREG(existing.st_mode) &&
      ::renameat2(AT_FDCWD, from.c_str(), AT_FDCWD, to.c_str(), RENAME_EXCHANGE) == 0) {
    ::unlink(from.c_str());  // the old file, now under the temporary name
    return;
  }
  // No file there, or a file system without the exchange (EINVAL): a rename as before.
  std::error_code ec;
  std::filesystem::rename(from, to, ec);
  if (ec) throw IOError("cannot write '" + to + "': " + ec.message());
}

}  // namespace basrelief
