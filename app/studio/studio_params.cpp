#include "studio_params.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

namespace basrelief::studio {

namespace {

double number_of(const nlohmann::json& v, const std::string& key) {
  if (!v.is_number()) throw InvalidInputError(key + " must be a number", key);
  const double x = v.get<double>();
  if (!std::isfinite(x)) throw InvalidInputError(key + " must be finite", key);
  return x;
}

std::string text_of(const nlohmann::json& v, const std::string& key) {
  if (v.is_string()) return v.get<std::string>();
  if (key == "k" && v.is_number()) {
    std::ostringstream s;
    s << v.get<double>();
    return s.str();
  }
  throw InvalidInputError(key + " must be a string", key);
}

bool flag_of(const nlohmann::json& v, const std::string& key) {
  if (!v.is_boolean()) throw InvalidInputError(key + " must be true or false", key);
  return v.get<bool>();
}

// The shortest text that reads back as v (the command line parses it with strtod).
std::string shortest(double v) {
  char text[32];
  for (int digits = 1; digits <= 17; ++digits) {
    std::snprintf(text, sizeof text, "%.*g", digits, v);
    if (std::strtod(text, nullptr) == v) break;
  }
  return text;
}

}  // namespace

StudioParams parse_params(const nlohmann::json& json, const StudioParams& base) {
  if (!json.is_object()) throw InvalidInputError("the parameters must be a JSON object");
  StudioParams p = base;
  for (const auto& [key, v] : json.items()) {
    if (key == "mesh") {
      p.mesh = text_of(v, key);
      parse_mesh_mode(p.mesh);
    } else if (key == "k") {
      p.k = text_of(v, key);
      parse_density_level(p.k);
    } else if (key == "beta") {
      p.beta = number_of(v, key);
    } else if (key == "delta") {
      p.delta = number_of(v, key);
    } else if (key == "max_slope") {
      p.max_slope = number_of(v, key);
    } else if (key == "energy") {
      p.energy = text_of(v, key);
      parse_energy(p.energy);
    } else if (key == "triangles") {
      const double t = number_of(v, key);
      if (t != std::floor(t) || t < 0 || t > 1e9 || t == 1)
        throw InvalidInputError("triangles must be 0 (none) or a whole number >= 2", key);
      p.triangles = static_cast<long>(t);
    } else if (key == "width_mm") {
      p.width_mm = number_of(v, key);
      if (!(p.width_mm > 0) || p.width_mm > 1e6)
        throw InvalidInputError("width_mm must be > 0", key);
    } else if (key == "height_mm") {
      p.height_mm = number_of(v, key);
      if (p.height_mm < 0) throw InvalidInputError("height_mm must be >= 0 (0 = as solved)", key);
    } else if (key == "solid") {
      p.solid = flag_of(v, key);
    } else if (key == "base") {
      p.base = number_of(v, key);
      if (p.base < 0) throw InvalidInputError("base must be >= 0 (0 = 5% of the width)", key);
    } else if (key == "compare_full") {
      p.compare_full = flag_of(v, key);
    } else if (key == "appearance") {
      p.appearance = flag_of(v, key);
    } else {
      throw InvalidInputError("unknown parameter '" + key + "'", key);
    }
  }
  return p;
}

nlohmann::json to_json(const StudioParams& p) {
  return {{"mesh", p.mesh},
          {"k", p.k},
          {"beta", p.beta},
          {"delta", p.delta},
          {"max_slope", p.max_slope},
          {"energy", p.energy},
          {"triangles", p.triangles},
          {"width_mm", p.width_mm},
          {"height_mm", p.height_mm},
          {"solid", p.solid},
          {"base", p.base},
          {"compare_full", p.compare_full},
          {"appearance", p.appearance}};
}

ReliefOptions relief_options(const StudioParams& p) {
  ReliefOptions o;
  o.method = Method::Paper;
  o.mesh = parse_mesh_mode(p.mesh);
  o.levels = {parse_density_level(p.k)};
  o.params.beta = p.beta;
  o.params.delta = p.delta;
  o.params.max_slope = p.max_slope;
  o.params.energy = parse_energy(p.energy);
  o.triangles = static_cast<std::size_t>(p.triangles);
  o.scale.width_mm = p.width_mm;
  o.scale.height = p.height_mm;
  o.solid = p.solid;
  o.base = p.solid ? p.base : 0;
  o.compare_with_full = o.mesh == MeshMode::Adaptive && p.compare_full;
  o.measure_appearance = p.appearance;
  apply_front_end_defaults(o, true);
  validate(o);
  return o;
}

std::vector<std::string> cli_arguments(const StudioParams& p) {
  std::vector<std::string> a = {"--mesh",      p.mesh,
                                "--k",         p.k,
                                "--beta",      shortest(p.beta),
                                "--delta",     shortest(p.delta),
                                "--max-slope", shortest(p.max_slope),
                                "--energy",    p.energy,
                                "--width-mm",  shortest(p.width_mm)};
  if (p.triangles > 0) a.insert(a.end(), {"--triangles", std::to_string(p.triangles)});
  if (p.height_mm > 0) a.insert(a.end(), {"--height", shortest(p.height_mm)});
  if (p.solid) a.emplace_back("--solid");
  if (p.solid && p.base > 0) a.insert(a.end(), {"--base", shortest(p.base)});
  return a;
}

Stroke parse_stroke(const nlohmann::json& j) {
  if (!j.is_object()) throw InvalidInputError("a stroke must be a JSON object");
  Stroke s;
  for (const auto& [key, v] : j.items()) {
    if (key == "brush") {
      if (!v.is_string()) throw InvalidInputError("brush must be a string", key);
      s.brush = parse_brush(v.get<std::string>());
    } else if (key == "radius" || key == "strength") {
      if (!v.is_number()) throw InvalidInputError(key + " must be a number", key);
      (key == "radius" ? s.radius : s.strength) = v.get<double>();
    } else if (key == "points") {
      if (!v.is_array() || v.empty() || v.size() > 100000)
        throw InvalidInputError("points must be an array of 1 to 100000 [x, y] pairs", key);
      for (const nlohmann::json& p : v) {
        if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
          throw InvalidInputError("each point must be [x, y] in pixels", key);
        s.points.emplace_back(p[0].get<double>(), p[1].get<double>());
      }
    } else {
      throw InvalidInputError("unknown stroke field '" + key + "'", key);
    }
  }
  if (s.points.empty()) throw InvalidInputError("a stroke needs points", "points");
  return s;
}

}  // namespace basrelief::studio
