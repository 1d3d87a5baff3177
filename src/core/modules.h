#pragma once
// basrelief's modules: the code that uses a heavy library only some stages need, built as a
// library of its own that libbasrelief opens (dlopen) the first time such a stage runs, so that
// every other run starts without loading it. Each module has one C entry point that returns a
// table of functions (exr_module.h, opencv_module.h say what each holds and why).

#include <string>

namespace basrelief::detail {

/// The entry point `entry` of module `file` (a file name such as "libbasrelief_exr.so.0.1"),
/// opened from the folder of the library that holds this function (libbasrelief), else from the
/// install's library folder; never closed. `purpose` says what needed it ("read 'a.exr'") and
/// `library` what the module wraps ("OpenEXR").
/// \throw IOError "cannot <purpose>: basrelief's <library> module ..." when it is missing or
///        lacks the entry point.
void* module_entry(const char* file, const char* entry, const std::string& purpose,
                   const char* library);

}  // namespace basrelief::detail
