// libFuzzer harness: the studio's request bodies (issue 15), the JSON a browser sends. The first
// byte picks the reader: even = the parameters (parse_params, then the library's options and the
// equivalent command line), odd = a stroke (parse_stroke), applied to a 48 x 48 image. Whatever
// parses must be accepted by the library or refused with one of its errors; an applied stroke
// must leave its box inside the image, unit normals on the object and (0, 0, 1) elsewhere.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "basrelief/edit.h"
#include "basrelief/render.h"
#include "studio/studio_params.h"

namespace br = basrelief;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const nlohmann::json json = nlohmann::json::parse(data + 1, data + size, nullptr, false);
  if (json.is_discarded()) return 0;
  try {
    if (data[0] % 2 == 0) {
      const br::studio::StudioParams params = br::studio::parse_params(json);
      br::validate(br::studio::relief_options(params));
      if (br::studio::cli_arguments(params).empty()) std::abort();
      return 0;
    }
    static const br::NormalImage original =
        br::render_analytic_normals(br::medallion_scene(), 48, 48);
    br::NormalImage image = original;
    const br::PixelBox box = br::apply_stroke(image, br::studio::parse_stroke(json), &original);
    if (!box.empty() && (box.col0 < 0 || box.row0 < 0 || box.col1 > 48 || box.row1 > 48))
      std::abort();
    for (std::size_t i = 0; i < image.pixel_count(); ++i) {
      const Eigen::Vector3f n = image.normals[i];
      if (image.foreground[i] ? !(std::abs(n.norm() - 1) < 1e-3f) : n != Eigen::Vector3f(0, 0, 1))
        std::abort();
    }
  } catch (const br::Error&) {
  }
  return 0;
}
