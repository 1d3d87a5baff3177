#include "core/modules.h"

#include <dlfcn.h>

#include <algorithm>
#include <filesystem>

#include "basrelief/types.h"
#include "core/opencv_module.h"

namespace basrelief::detail {

void* module_entry(const char* file, const char* entry, const std::string& purpose,
                   const char* library) {
  namespace fs = std::filesystem;
  std::string path = fs::path(BASRELIEF_MODULE_DIR) / file;
  Dl_info self;
  if (::dladdr(reinterpret_cast<void*>(&module_entry), &self) && self.dli_fname) {
    const fs::path beside = fs::path(self.dli_fname).parent_path() / file;
    std::error_code ec;
    if (fs::exists(beside, ec)) path = beside.string();
  }
  void* module = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!module) {
    std::string why = ::dlerror();
    std::replace(why.begin(), why.end(), '\n', ' ');
    throw IOError("cannot " + purpose + ": basrelief's " + library + " module is missing (" + why +
                  ")");
  }
  void* address = ::dlsym(module, entry);
  if (!address)
    throw IOError("cannot " + purpose + ": " + path + " is not basrelief's " + library +
                  " module (no " + entry + ")");
  return address;
}

const OpencvOps& opencv_ops(const std::string& purpose) {
  // A failed load throws and is tried again by the next call (the static stays unset).
  static const OpencvOps& ops = *reinterpret_cast<decltype(&basrelief_opencv_ops_v1)>(
      module_entry(BASRELIEF_OPENCV_MODULE, "basrelief_opencv_ops_v1", purpose, "OpenCV"))();
  return ops;
}

}  // namespace basrelief::detail
