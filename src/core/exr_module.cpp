// basrelief's OpenEXR module (libbasrelief_exr): EXR decoding and encoding with OpenEXR, in a
// library of its own that libbasrelief opens on the first EXR file (core/exr_module.h says why).

#include "core/exr_module.h"

#include <IexBaseExc.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <new>
#include <ostream>

#include "basrelief/types.h"
#include "core/raster_codecs.h"

namespace basrelief::detail {
namespace {

// Reads an EXR file held in memory; OpenEXR's own readers take a file name or an IStream.
class MemoryIStream : public Imf::IStream {
 public:
  MemoryIStream(const std::uint8_t* data, std::size_t size)
      : Imf::IStream("memory"), data_(data), size_(size) {}
  bool read(char c[], int n) override {
    if (n < 0 || static_cast<std::uint64_t>(n) > size_ - std::min<std::uint64_t>(at_, size_))
      throw Iex::InputExc("unexpected end of file");
    std::memcpy(c, data_ + at_, static_cast<std::size_t>(n));
    at_ += static_cast<std::uint64_t>(n);
    return at_ < size_;
  }
  std::uint64_t tellg() override { return at_; }
  void seekg(std::uint64_t pos) override { at_ = pos; }

 private:
  const std::uint8_t* data_;
  std::uint64_t size_, at_ = 0;
};

// OpenEXR seeks back to write the offset table, so it writes to memory first. Its OutputFile
// writes that table in its destructor and swallows any exception there: failures are recorded.
class MemoryOStream : public Imf::OStream {
 public:
  MemoryOStream() : Imf::OStream("memory") {}
  void write(const char c[], int n) override {
    try {
      const std::size_t end = static_cast<std::size_t>(at_) + static_cast<std::size_t>(n);
      if (end > bytes_.size()) bytes_.resize(end);
      std::memcpy(bytes_.data() + at_, c, static_cast<std::size_t>(n));
      at_ = end;
    } catch (...) {
      failed_ = true;
      throw;
    }
  }
  std::uint64_t tellp() override { return at_; }
  void seekp(std::uint64_t pos) override { at_ = pos; }
  [[nodiscard]] const std::vector<char>& bytes() const { return bytes_; }
  [[nodiscard]] bool failed() const { return failed_; }

 private:
  std::vector<char> bytes_;
  std::uint64_t at_ = 0;
  bool failed_ = false;
};

// An exception's message on one line (OpenEXR's may span several).
std::string one_line(const char* what) {
  std::string s(what);
  std::replace(s.begin(), s.end(), '\n', ' ');
  return s;
}

DecodedImage decode(const std::uint8_t* data, std::size_t size, const std::string& name, bool grey,
                    std::uint64_t max_pixels) {
  try {
    MemoryIStream stream(data, size);
    Imf::InputFile file(stream);
    if (!file.isComplete()) throw IOError("cannot read " + name + ": truncated OpenEXR");
    const Imf::Header& header = file.header();
    const Imath::Box2i window = header.dataWindow();
    const Imf::ChannelList& list = header.channels();
    auto has = [&](const char* c) { return list.findChannel(c) != nullptr; };
    std::vector<const char*> names;
    if (has("R") && has("G") && has("B"))
      names = {"R", "G", "B"};
    else if (has("Y"))
      names = {"Y"};
    else if (has("Z"))
      names = {"Z"};
    else
      throw InvalidInputError(name + " has no colour or depth channels (R, G, B, Y or Z)");
    if (has("A") && !grey) names.push_back("A");
    check_image_size(std::int64_t{window.max.x} - window.min.x + 1,
                     std::int64_t{window.max.y} - window.min.y + 1, max_pixels, name);
    const int w = window.max.x - window.min.x + 1, h = window.max.y - window.min.y + 1;
    const std::size_t ch = names.size();
    auto pixels = std::make_shared<std::vector<float>>(static_cast<std::size_t>(w) * h * ch);
    Imf::FrameBuffer frame;
    for (std::size_t k = 0; k < ch; ++k)
      frame.insert(names[k], Imf::Slice::Make(Imf::FLOAT, pixels->data() + k, window,
                                              ch * sizeof(float), ch * sizeof(float) * w));
    file.setFrameBuffer(frame);
    file.readPixels(window.min.y, window.max.y);

    DecodedImage out;
    out.width = w;
    out.height = h;
    out.depth = SampleDepth::F32;
    out.distance = names.front() == std::string("Z");
    if (grey && ch == 3) {
      // A mask: nonzero where any colour channel is.
      auto reduced = std::make_shared<std::vector<float>>(static_cast<std::size_t>(w) * h);
      for (std::size_t i = 0; i < reduced->size(); ++i)
        (*reduced)[i] = std::max({(*pixels)[3 * i], (*pixels)[3 * i + 1], (*pixels)[3 * i + 2]});
      pixels = reduced;
    }
    out.channels = grey ? 1 : static_cast<int>(ch);
    out.data = pixels->data();
    out.row_bytes =
        static_cast<std::size_t>(w) * static_cast<std::size_t>(out.channels) * sizeof(float);
    out.owner = pixels;
    return out;
  } catch (const Error&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw;
  } catch (const std::exception& e) {
    throw IOError("cannot read " + name + ": not a readable OpenEXR image (" + one_line(e.what()) +
                  ")");
  }
}

void write(std::ostream& out, int width, int height, const std::vector<std::string>& names,
           const std::vector<float>& interleaved, const std::string& what) {
  const std::size_t ch = names.size();
  MemoryOStream memory;
  try {
    Imf::Header header(width, height);
    header.compression() = Imf::ZIP_COMPRESSION;
    Imf::FrameBuffer frame;
    for (std::size_t k = 0; k < ch; ++k) {
      header.channels().insert(names[k], Imf::Channel(Imf::FLOAT));
      // OpenEXR's slices take a non-const pointer for reading and writing alike.
      frame.insert(
          names[k],
          Imf::Slice(Imf::FLOAT,
                     const_cast<char*>(reinterpret_cast<const char*>(interleaved.data() + k)),
                     ch * sizeof(float), ch * sizeof(float) * width));
    }
    Imf::OutputFile file(memory, header);
    file.setFrameBuffer(frame);
    file.writePixels(height);
  } catch (const std::bad_alloc&) {
    throw;
  } catch (const std::exception& e) {
    throw IOError("cannot encode " + what + " (" + one_line(e.what()) + ")");
  }
  if (memory.failed()) throw IOError("cannot encode " + what);
  out.write(memory.bytes().data(), static_cast<std::streamsize>(memory.bytes().size()));
  if (!out) throw IOError("cannot write " + what + ": the stream failed");
}

}  // namespace
}  // namespace basrelief::detail

extern "C" __attribute__((visibility("default"))) const basrelief::detail::ExrCodec*
basrelief_exr_codec_v1() {
  static const basrelief::detail::ExrCodec codec{basrelief::detail::decode,
                                                 basrelief::detail::write};
  return &codec;
}
