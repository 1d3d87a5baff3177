// Several reliefs in one shaded picture, in a grid (the figure of the README's "Depth input and
// other methods": one row per model, one column per method). Each mesh keeps its own units; they
// are placed left to right, top to bottom, a tenth of the largest one apart, and drawn from
// below at 55 degrees.
//
//   side_by_side OUT.png COLUMNS SIZE MESH...
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "basrelief/export.h"
#include "basrelief/io.h"

namespace br = basrelief;

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr, "usage: %s OUT.png COLUMNS SIZE MESH...\n", argv[0]);
    return 2;
  }
  try {
    const int columns = std::max(1, std::atoi(argv[2]));
    std::vector<br::ReliefMesh> meshes;
    for (int i = 4; i < argc; ++i) meshes.push_back(br::read_mesh(argv[i]));
    const int rows = (static_cast<int>(meshes.size()) + columns - 1) / columns;
    // Columns as wide as the widest mesh, each row as tall as its tallest.
    double cell_w = 0, largest = 0;
    std::vector<double> row_h(static_cast<std::size_t>(rows), 0.0);
    for (std::size_t k = 0; k < meshes.size(); ++k) {
      const auto& v = meshes[k].vertices;
      const double w = v.col(0).maxCoeff() - v.col(0).minCoeff();
      const double h = v.col(1).maxCoeff() - v.col(1).minCoeff();
      cell_w = std::max(cell_w, w);
      double& rh = row_h[k / static_cast<std::size_t>(columns)];
      rh = std::max(rh, h);
      largest = std::max({largest, w, h});
    }
    const double gap = 0.1 * largest;
    br::ReliefMesh all;
    Eigen::Index nv = 0, nf = 0;
    for (const auto& m : meshes) {
      nv += m.vertices.rows();
      nf += m.triangles.rows();
    }
    all.vertices.resize(nv, 3);
    all.triangles.resize(nf, 3);
    nv = nf = 0;
    double top = 0;  // of the current row, going down
    for (std::size_t k = 0; k < meshes.size(); ++k) {
      const auto& m = meshes[k];
      const int col = static_cast<int>(k) % columns;
      const std::size_t row = k / static_cast<std::size_t>(columns);
      if (col == 0 && row > 0) top -= row_h[row - 1] + gap;
      const Eigen::RowVector3d offset(col * (cell_w + gap) - m.vertices.col(0).minCoeff(),
                                      top - row_h[row] - m.vertices.col(1).minCoeff(), 0);
      all.vertices.middleRows(nv, m.vertices.rows()) = m.vertices.rowwise() + offset;
      all.triangles.middleRows(nf, m.triangles.rows()) = m.triangles.array() + static_cast<int>(nv);
      nv += m.vertices.rows();
      nf += m.triangles.rows();
    }
    br::RenderOptions view;
    view.size = std::atoi(argv[3]);
    view.margin = 0.02;
    view.flat = true;
    // From below at 55 degrees (so the height shows and rows stay level), lit, as every
    // preview, from the viewer's upper left.
    view.use_angles = true;
    view.azimuth_deg = 0;
    view.elevation_deg = -55;
    br::write_mesh_preview(argv[1], all, view);
  } catch (const br::Error& e) {
    std::fprintf(stderr, "side_by_side: %s\n", e.what());
    return 1;
  }
  return 0;
}
