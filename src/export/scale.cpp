#include <algorithm>
#include <cstdio>
#include <ostream>
#include <string>

#include "basrelief/export.h"
#include "core/atomic_file.h"

namespace basrelief {

namespace {

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

}  // namespace

double apply_output_scale(ReliefMesh& relief, const OutputScale& scale) {
  // NaN fails every comparison, so the checks are written to catch it too.
  if (!(scale.height >= 0))
    throw InvalidInputError("the target height must be > 0 (got " + number(scale.height) + ")",
                            "scale.height");
  if (!(scale.width_mm >= 0))
    throw InvalidInputError("the target width must be > 0 mm (got " + number(scale.width_mm) + ")",
                            "scale.width_mm");
  double factor = 1.0;
  if (scale.width_mm > 0) {
    const double extent = relief.vertices.col(0).maxCoeff() - relief.vertices.col(0).minCoeff();
    if (!(extent > 0)) throw InvalidInputError("the relief has no width to scale");
    factor = scale.width_mm / extent;
    relief.vertices *= factor;
  }
  if (scale.height > 0) {
    const double top = relief.vertices.col(2).maxCoeff();
    if (!(top > 1e-12 * std::max(1.0, factor)))
      throw InvalidInputError(
          "the relief is flat (highest point at 0): cannot scale it to a target height",
          "scale.height");
    relief.vertices.col(2) *= scale.height / top;
  }
  return factor;
}

double output_z_scale(const OutputScale& scale, double top, double x_extent) {
  if (scale.height > 0) return scale.height / std::max(top, 1e-12);
  if (scale.width_mm > 0) return scale.width_mm / std::max(x_extent, 1e-12);
  return 1.0;
}

void write_text_file(const std::string& path, const std::string& text) {
  detail::write_file_atomically(path, [&](std::ostream& out) { out << text; });
}

const char* origin_name(Origin origin) {
  switch (origin) {
    case Origin::Image:
      return "image";
    case Origin::Bottom:
      return "bottom";
    case Origin::Top:
      return "top";
    case Origin::Center:
      break;
  }
  return "center";
}

Eigen::Vector3d origin_offset(const ReliefMesh& mesh, Origin origin) {
  if (origin == Origin::Image) return Eigen::Vector3d::Zero();
  if (mesh.vertices.rows() == 0) throw InvalidInputError("the mesh has no vertices");
  const Eigen::Vector3d lo = mesh.vertices.colwise().minCoeff().transpose();
  const Eigen::Vector3d hi = mesh.vertices.colwise().maxCoeff().transpose();
  const double z = origin == Origin::Bottom ? lo.z()
                   : origin == Origin::Top  ? hi.z()
                                            : 0.5 * (lo.z() + hi.z());
  return {-lo.x(), -lo.y(), -z};
}

}  // namespace basrelief
