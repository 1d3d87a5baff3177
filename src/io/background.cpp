#include "io/background.h"

#include <cctype>
#include <cstdio>

namespace basrelief {

namespace {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

Background parse_background(const std::string& text) {
  const std::string t = lower(text);
  Background b;
  if (t == "auto") return b;
  if (t == "none" || t == "mask") {
    b.mode = t == "none" ? BackgroundMode::None : BackgroundMode::Mask;
    return b;
  }
  b.mode = BackgroundMode::Colour;
  auto set = [&](int r, int g, int bl) {
    b.colour = {r / 255.0, g / 255.0, bl / 255.0};
    return b;
  };
  if (t == "white") return set(255, 255, 255);
  if (t == "black") return set(0, 0, 0);
  if (t == "grey" || t == "gray") return set(128, 128, 128);
  int r = 0, g = 0, bl = 0, used = 0;
  if (t.size() == 7 && t[0] == '#' &&
      t.find_first_not_of("0123456789abcdef", 1) == std::string::npos) {
    const auto hex = [&](std::size_t at) { return std::stoi(t.substr(at, 2), nullptr, 16); };
    return set(hex(1), hex(3), hex(5));
  }
  if (std::sscanf(t.c_str(), "%d,%d,%d%n", &r, &g, &bl, &used) == 3 &&
      used == static_cast<int>(t.size()) &&
      t.find_first_not_of("0123456789, ") == std::string::npos && r <= 255 && g <= 255 && bl <= 255)
    return set(r, g, bl);
  throw InvalidInputError("the background '" + text +
                              "' is not auto, none, mask, white, black, grey, #rrggbb or r,g,b "
                              "(0-255 each)",
                          "background");
}

std::string background_name(const Background& background) {
  switch (background.mode) {
    case BackgroundMode::Auto:
      return "auto";
    case BackgroundMode::None:
      return "none";
    case BackgroundMode::Mask:
      return "mask";
    case BackgroundMode::Colour:
      break;
  }
  char text[16];
  const auto byte = [](double v) {
    return static_cast<unsigned>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
  };
  std::snprintf(text, sizeof text, "#%02x%02x%02x", byte(background.colour[0]),
                byte(background.colour[1]), byte(background.colour[2]));
  return std::string("colour ") + text;
}

}  // namespace basrelief

namespace basrelief::detail {

std::vector<std::size_t> border_ring(int w, int h) {
  std::vector<std::size_t> ring;
  ring.reserve(2 * static_cast<std::size_t>(w + h));
  auto at = [&](int c, int r) { return static_cast<std::size_t>(r) * w + c; };
  for (int c = 0; c < w; ++c) ring.push_back(at(c, 0));
  for (int r = 1; r < h; ++r) ring.push_back(at(w - 1, r));
  if (h > 1)
    for (int c = w - 2; c >= 0; --c) ring.push_back(at(c, h - 1));
  if (w > 1)
    for (int r = h - 2; r >= 1; --r) ring.push_back(at(0, r));
  return ring;
}

std::string describe_pixels(std::size_t count) {
  return std::to_string(count) + (count == 1 ? " pixel" : " pixels");
}

std::string describe_value(const float* values, std::size_t n, double shown) {
  std::string out = n == 1 ? "value " : "colour (";
  for (std::size_t k = 0; k < n; ++k) {
    char text[32];
    std::snprintf(text, sizeof text, "%.6g", values[k] * shown);
    out += (k > 0 ? ", " : "") + std::string(text);
  }
  return n == 1 ? out : out + ")";
}

void check_background_mode(const BackgroundInputs& in) {
  const BackgroundMode mode = in.background.mode;
  if (mode == BackgroundMode::Mask && !in.mask.given())
    throw InvalidInputError("the background is the mask, but no mask is given", "background");
  if ((mode == BackgroundMode::None || mode == BackgroundMode::Colour) && in.mask.given())
    throw InvalidInputError("a mask is given, but the background is " +
                                background_name(in.background) + " (the mask would be ignored)",
                            "background");
  if (mode == BackgroundMode::Colour)
    for (double c : in.background.colour)
      if (!(c >= 0 && c <= 1))
        throw InvalidInputError("a background colour's channels are in [0, 1]", "background");
}

std::string near_uniform_border_warning(const std::vector<std::vector<float>>& channels,
                                        float tolerance, double shown) {
  if (channels.empty() || channels[0].empty()) return {};
  const std::size_t n = channels[0].size();
  std::vector<float> median(channels.size());
  for (std::size_t k = 0; k < channels.size(); ++k) {
    std::vector<float> sorted = channels[k];
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(n / 2),
                     sorted.end());
    median[k] = sorted[n / 2];
  }
  auto distance = [&](std::size_t a, auto&& other) {
    float d = 0;
    for (std::size_t k = 0; k < channels.size(); ++k)
      d = std::max(d, std::abs(channels[k][a] - other(k)));
    return d;
  };
  std::size_t within = 0;
  double deviation = 0, step = 0;
  for (std::size_t j = 0; j < n; ++j) {
    const float d = distance(j, [&](std::size_t k) { return median[k]; });
    within += d <= tolerance ? 1 : 0;
    deviation += d;
    const std::size_t next = (j + 1) % n;
    step += distance(j, [&](std::size_t k) { return channels[k][next]; });
  }
  // Noise changes from one pixel to the next about as much as it strays from the median; the
  // margin of a smooth relief changes little between neighbours and much along the border.
  if (4 * within < 3 * n || deviation == 0 || step < 0.5 * deviation) return {};
  std::string colour = describe_value(median.data(), median.size(), shown);
  return "the border looks like a background (" + std::to_string(100 * within / n) +
         "% of it within " + std::to_string(static_cast<int>(std::lround(tolerance * 255))) +
         "/255 of " + colour +
         ") but is not one uniform colour, so no background was taken; give the background "
         "colour or a mask if it is one";
}

}  // namespace basrelief::detail
