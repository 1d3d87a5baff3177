// The report of a relief as JSON (docs/report-schema.md, schema version kReportSchemaVersion).

#include "basrelief/report.h"

#include <nlohmann/json.hpp>

namespace basrelief {

namespace {

using Json = nlohmann::ordered_json;

void add_times(Json& out, const StageTimes& times) {
  for (const auto& [stage, seconds] : times) out[stage] = seconds;
}

Json error_json(const HeightError& e, MeshMode mode) {
  if (mode == MeshMode::Full)
    return {{"rms", 0.0},
            {"max", 0.0},
            {"p99", 0.0},
            {"full_height_range_px", e.reference_range},
            {"units", "the full-resolution relief itself"}};
  return {{"rms", e.rms},
          {"max", e.max},
          {"p99", e.p99},
          {"rms_within_5px_of_outline", e.rms_near_outline},
          {"rms_interior", e.rms_interior},
          {"full_height_range_px", e.reference_range},
          {"units", "fraction of the full-resolution relief's height range"}};
}

}  // namespace

const char* mesh_mode_name(MeshMode mode) {
  switch (mode) {
    case MeshMode::Adaptive:
      return "adaptive";
    case MeshMode::Full:
      return "full";
    case MeshMode::Error:
      return "error";
  }
  return "adaptive";
}

std::string relief_report_json(const ReliefResult& result, std::size_t index,
                               const ReliefOptions& options, const ReportContext& context) {
  if (index >= result.levels.size())
    throw InvalidInputError("the result has " + std::to_string(result.levels.size()) +
                            " levels, not " + std::to_string(index + 1));
  const ReliefLevel& level = result.levels[index];
  const LoadReport& load = context.load;
  Json report;
  report["schema"] = "basrelief-report";
  report["schema_version"] = kReportSchemaVersion;
  if (context.depth_load) {
    const DepthLoadReport& d = *context.depth_load;
    report["input"] = {{"path", context.input_path},
                       {"kind", "depth"},
                       {"width", result.width},
                       {"height", result.height},
                       {"channels", d.channels},
                       {"bits", d.bits},
                       {"background_from", d.background_from},
                       {"background_decision", d.background_decision},
                       {"background_pixels", d.background_pixels},
                       {"foreground_pixels", d.foreground_pixels},
                       {"nan_pixels", d.nan_pixels},
                       {"depth_scale_px", d.depth_scale},
                       {"depth_scale_from", d.depth_scale_from},
                       {"ground_value", d.ground},
                       {"value_min", d.value_min},
                       {"value_max", d.value_max},
                       {"distance_channel", d.distance_channel},
                       {"warnings", d.warnings}};
  } else {
    report["input"] = {{"path", context.input_path},
                       {"kind", "normals"},
                       {"width", result.width},
                       {"height", result.height},
                       {"channels", load.channels},
                       {"bits", load.bits},
                       {"background_from", load.background_from},
                       {"background_decision", load.background_decision},
                       {"background_pixels", load.background_pixels},
                       {"background_colour", load.background_colour},
                       {"foreground_pixels", load.foreground_pixels},
                       {"repaired_pixels", load.repaired_pixels},
                       {"normal_y", load.flipped_y ? "down" : "up"},
                       {"normal_y_decision", load.normal_y_decision},
                       {"warnings", load.warnings}};
  }
  Json method = {{"name", method_name(result.method)},
                 {"blur_sigma_px", options.depth_filter.blur_sigma},
                 {"gamma", options.depth_filter.gamma}};
  if (result.method == Method::Weyrich2007)
    method["weyrich2007"] = {{"alpha", options.weyrich.alpha},
                             {"tau", options.weyrich.tau},
                             {"silhouette_step", options.weyrich.silhouette_step},
                             {"unsharp_sigma_px", options.weyrich.unsharp_sigma},
                             {"unsharp_gain", options.weyrich.unsharp_gain}};
  if (result.method == Method::Sun2009)
    method["sun2009"] = {{"windows", options.sun.windows},
                         {"clip", options.sun.clip},
                         {"bins", options.sun.bins},
                         {"weight_power", options.sun.weight_power},
                         {"weight_floor", options.sun.weight_floor},
                         {"slope_cap", options.sun.slope_cap},
                         {"height_px", options.sun.height}};
  if (result.method == Method::Schuller2014)
    method["schuller2014"] = {{"height_px", options.schuller.height},
                              {"view_distance", options.schuller.view_distance},
                              {"occluded_weight", options.schuller.occluded_weight},
                              {"depth_order", options.schuller.depth_order},
                              {"tolerance", options.schuller.solver.tolerance}};
  if (result.method == Method::Ji2014)
    method["ji2014"] = {{"max_slope", options.ji.max_slope},
                        {"alpha", options.ji.alpha},
                        {"style", options.ji.style},
                        {"target_height", options.ji.target_height},
                        {"outline", options.ji.outline == Ji2014Outline::Free ? "free" : "zero"},
                        {"outline_step", options.ji.outline_step},
                        {"layer_step", options.ji.layer_step},
                        {"layers", !options.ji.layers.empty()}};
  report["method"] = method;
  if (result.mesh == MeshMode::Adaptive)
    report["features"] = {{"pixels", result.features.count},
                          {"canny_low", result.features.canny_low},
                          {"canny_high", result.features.canny_high}};

  const MeshStats& stats = level.stats;
  Json mesh;
  mesh["mode"] = mesh_mode_name(result.mesh);
  mesh["cutout"] = options.cutout;
  if (!level.name.empty()) mesh["level"] = level.name;
  switch (result.mesh) {
    case MeshMode::Full:
      mesh["diagonal"] = options.diagonal == GridDiagonal::Rising ? "rising" : "falling";
      break;
    case MeshMode::Adaptive:
      mesh["k"] = level.k;
      mesh["density_scale"] = level.density_scale;
      mesh["sites"] = level.adaptive.sites;
      mesh["anchored_sites"] = level.adaptive.anchors;
      mesh["predicted_sites"] = level.adaptive.predicted_sites;
      mesh["cvt_iterations"] = level.adaptive.cvt_iterations;
      mesh["cvt_energy"] = level.adaptive.cvt_energy;
      mesh["resample_rounds"] = level.resample_rounds;
      if (options.triangles > 0) mesh["triangle_target"] = options.triangles;
      break;
    case MeshMode::Error: {
      const ErrorMeshSummary& e = level.error_mesh;
      mesh["max_error_requested_px"] = e.requested_px;
      mesh["triangle_budget"] = e.triangle_budget;
      mesh["insertions"] = e.insertions;
      mesh["pieces"] = e.pieces;
      mesh["triangulation"] =
          e.triangulation == ErrorMeshTriangulation::Delaunay ? "delaunay" : "data-dependent";
      mesh["max_error_px"] = e.max_error_px;
      mesh["max_error"] = e.max_error_px * level.z_scale;
      mesh["max_error_requested"] = e.requested_px * level.z_scale;
      mesh["max_error_percent_of_height"] = 100.0 * e.max_error_px / e.height_range_px;
      mesh["meshing_rounds"] = level.resample_rounds;
      break;
    }
  }
  mesh["full_resolution_facets"] = stats.full_facets;
  mesh["full_resolution_object_facets"] = stats.full_object_facets;
  mesh["facet_ratio"] = stats.facet_ratio;
  mesh["object_facet_ratio"] = stats.object_facet_ratio;
  mesh["vertices"] = stats.vertices;
  mesh["facets"] = stats.facets;
  mesh["object_facets"] = stats.object_facets;
  if (options.solid) {
    mesh["solid_vertices"] = stats.solid_vertices;
    mesh["solid_facets"] = stats.solid_facets;
  }
  report["mesh"] = mesh;

  const SolveReport& solve = level.solve;
  report["solve"] = {{"solver", solve.solver},
                     {"unknowns", solve.unknowns},
                     {"nonzeros", solve.nonzeros},
                     {"iterations", solve.iterations},
                     {"relative_residual", solve.relative_residual}};
  if (level.error_vs_full) report["error_vs_full"] = error_json(*level.error_vs_full, result.mesh);
  if (level.appearance)
    report["appearance_error"] = {{"mean", level.appearance->mean},
                                  {"median", level.appearance->median},
                                  {"p95", level.appearance->p95},
                                  {"max", level.appearance->max},
                                  {"rms", level.appearance->rms},
                                  {"pixels", level.appearance->pixels},
                                  {"uncovered", level.appearance->uncovered},
                                  {"units", "degrees"}};
  report["params"] = {
      {"beta", options.params.beta},
      {"delta", options.params.delta},
      {"energy", options.params.energy == Energy::Gradient ? "gradient" : "paper"},
      {"max_slope", options.params.max_slope},
      {"facet_target", options.params.facet_target == FacetTarget::Pixels ? "pixels" : "vertices"}};
  report["heights"] = {{"min", level.z_min},
                       {"max", level.z_max},
                       {"units", level.units},
                       {"xy_scale", level.xy_scale},
                       {"z_scale", level.z_scale},
                       {"origin", origin_name(options.origin)},
                       {"offset", {level.offset.x(), level.offset.y(), level.offset.z()}}};
  report["warnings"] = level.warnings;
  report["output"] = context.output_path;
  Json bytes = Json::object();
  for (const auto& [role, count] : context.bytes_written) bytes[role] = count;
  report["bytes_written"] = bytes;
  if (context.heightmap_z_white)
    report["heightmap"] = {{"z_black", level.offset.z() + 0.0},
                           {"z_white", *context.heightmap_z_white + level.offset.z()},
                           {"units", level.units}};
  Json seconds = Json::object();
  add_times(seconds, context.seconds_before);
  add_times(seconds, result.seconds);
  add_times(seconds, level.seconds);
  add_times(seconds, context.seconds_after);
  report["seconds"] = seconds;
  return report.dump(2) + "\n";
}

}  // namespace basrelief
