#pragma once
// Writing outputs so that a failure never leaves a half-written file behind: everything goes to a
// temporary file beside the target, which is renamed over the target only once complete.

#include <functional>
#include <iosfwd>
#include <string>

namespace basrelief::detail {

/// Calls write(stream) on a temporary file in the target's folder, then renames it to path.
/// On any exception the temporary file is removed and the exception rethrown.
/// \throw IOError if the folder is missing or the file cannot be written.
void write_file_atomically(const std::string& path,
                           const std::function<void(std::ostream&)>& write);

/// Lower-cased extension with the dot (".png"), or "" when there is none.
std::string lower_extension(const std::string& path);

}  // namespace basrelief::detail
