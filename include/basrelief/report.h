#pragma once
/// \file report.h
/// The relief report: every figure and stage time of one level of make_relief as JSON, in the
/// versioned schema documented in docs/report-schema.md. The command line's `--report` and the
/// Python module's report dict are this text.

#include <cstddef>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "basrelief/io.h"
#include "basrelief/pipeline.h"

namespace basrelief {

/// Version of the report's schema; raised when a field changes meaning or goes away.
constexpr int kReportSchemaVersion = 1;

/// What the caller of make_relief knows that the result does not: where the input came from and
/// what was written.
struct ReportContext {
  std::string input_path;  ///< Empty for an image built in memory.
  LoadReport load;         ///< How the image was read (see load_normal_image).
  /// How a depth image was read (see load_depth_image), for a depth input.
  std::optional<DepthLoadReport> depth_load;
  std::string output_path;
  /// Bytes of each file written, by role ("mesh", "heightmap", "preview"), in order.
  std::vector<std::pair<std::string, std::size_t>> bytes_written;
  StageTimes seconds_before;  ///< Stages before make_relief (e.g. "load"), in order.
  StageTimes seconds_after;   ///< Stages after it (e.g. "write", "total"), in order.
  /// A heightmap written: the height its white stands for, in the level's output units.
  std::optional<double> heightmap_z_white;
};

/// The report of level `level` of `result` as indented JSON text (ends with a newline).
/// \throw InvalidInputError if `level` is out of range.
std::string relief_report_json(const ReliefResult& result, std::size_t level,
                               const ReliefOptions& options, const ReportContext& context = {});

/// "adaptive", "full" or "error".
const char* mesh_mode_name(MeshMode mode);

}  // namespace basrelief
