#pragma once
// The studio's choices (the page's sliders and fields, as JSON) as the library's ReliefOptions:
// the same options the command line builds from the same choices, through the same library
// parsers and defaults (parse_mesh_mode, parse_density_level, apply_front_end_defaults), so a
// mesh downloaded from the studio is the one `basrelief relief` writes (see cli_arguments).

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "basrelief/edit.h"
#include "basrelief/pipeline.h"

namespace basrelief::studio {

/// The studio's parameters with their defaults (those of `basrelief relief`, except the mesh:
/// the paper's adaptive mesh at k = 5/9, whose session re-solves on a kept factorisation; and
/// millimetres always, 100 mm wide unless said).
struct StudioParams {
  std::string mesh = "adaptive";  // adaptive, full, error
  std::string k = "5/9";
  double beta = 0.1, delta = 15.0, max_slope = 5.0;
  std::string energy = "gradient";
  long triangles = 0;     // 0 = none
  double width_mm = 100;  // the relief's width in mm
  double height_mm = 0;   // its highest point in mm; 0 = as solved
  bool solid = false;
  double base = 0;            // with solid, mm; 0 = 5% of the width
  bool compare_full = false;  // adaptive: also solve at full resolution (max error figure)
  // Measure the appearance error with every update (a tenth of a run's time; the page asks for
  // the heat map separately).
  bool appearance = false;
};

/// Reads `json` (an object whose keys are StudioParams' fields; missing keys keep `base`'s
/// values) into a copy of `base`. \throw InvalidInputError for a key it does not know, a value
/// of the wrong type or out of range (parameter: the key).
StudioParams parse_params(const nlohmann::json& json, const StudioParams& base = {});
nlohmann::json to_json(const StudioParams& params);

/// The library's options for these parameters. \throw InvalidInputError as the library's
/// parsers and validate().
ReliefOptions relief_options(const StudioParams& params);

/// A stroke from the page's JSON ({"brush", "radius", "strength", "points": [[x, y], ...]}).
/// \throw InvalidInputError for anything else (parameter: the field); the values' ranges are
/// apply_stroke's to check.
Stroke parse_stroke(const nlohmann::json& json);

/// The `basrelief relief` arguments (after INPUT -o OUTPUT.stl) that build the same relief.
std::vector<std::string> cli_arguments(const StudioParams& params);

}  // namespace basrelief::studio
