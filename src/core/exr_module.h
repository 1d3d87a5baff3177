#pragma once
// EXR files are decoded and encoded by basrelief's OpenEXR module, a library of its own
// (libbasrelief_exr, installed beside libbasrelief) that libbasrelief opens on the first EXR file.
//
// Why: OpenEXR and the Iex, IlmThread and Imath libraries it needs cost every run 4.0 M
// instructions of dynamic loading before `main` (callgrind: 19.5 M against 15.5 M for an empty
// program linked with basrelief's libraries with and without them), and most runs read PNG. Its
// API is C++ (classes, exceptions, virtual streams), which cannot be forwarded through dlsym as
// Embree's C functions are (deferred_libraries.cpp): the code that uses it moves instead.

#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "core/image_codec.h"

namespace basrelief::detail {

/// What the module gives: image_codec.h's decode_image (EXR branch) and write_exr.
struct ExrCodec {
  DecodedImage (*decode)(const std::uint8_t* data, std::size_t size, const std::string& name,
                         bool grey, std::uint64_t max_pixels);
  void (*write)(std::ostream& out, int width, int height, const std::vector<std::string>& names,
                const std::vector<float>& interleaved, const std::string& what);
};

/// The module's codec, opened on the first call (beside the library that holds this function,
/// else in the install's library folder). `purpose` says what needed it ("read 'a.exr'").
/// \throw IOError naming the module when it is missing or not this version's.
const ExrCodec& exr_codec(const std::string& purpose);

}  // namespace basrelief::detail

/// The module's one entry point (a C name, looked up with dlsym).
extern "C" const basrelief::detail::ExrCodec* basrelief_exr_codec_v1();
