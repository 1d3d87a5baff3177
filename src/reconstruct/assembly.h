#pragma once
// The normal equations of the global blending energy, assembled straight into compressed rows.
// A generic triplet list sorted afterwards costs about three times as much at a million vertices
// (issue 2's measurements), and the pattern is known from the triangles alone.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <vector>

#include "basrelief/reconstruct.h"

namespace basrelief::detail {

/// Local terms of one facet: its energy is z^T K z - 2 z^T C g + const for heights z (3) and
/// target slope g (2).
struct FacetTerms {
  Eigen::Matrix3d K;
  Eigen::Matrix<double, 3, 2> C;
};

/// K and C of facet f for the chosen energy.
FacetTerms facet_terms(const PlanarMesh& mesh, Eigen::Index f, Energy energy);
/// The same for the facet with corners p (3 by 2, in the facet's vertex order).
FacetTerms facet_terms(const Eigen::Matrix<double, 3, 2>& p, Energy energy);

/// Target slope (-n_x, -n_y) / n_z of the sum n of a facet's vertex normals, clamped to
/// |g| <= max_slope.
Eigen::Vector2d clamped_slope(const Eigen::Vector3d& n, double max_slope);

/// One third of the area of the facets around each vertex (square pixels), #V.
std::vector<double> vertex_areas(const PlanarMesh& mesh);

/// The symmetric matrix of the normal equations restricted to the free (non-fixed) vertices,
/// in compressed rows with full (upper and lower) storage, columns sorted in each row.
struct NormalMatrix {
  int size = 0;
  std::vector<int> row_start;  // size + 1
  std::vector<int> columns;
  std::vector<double> values;
  std::vector<int> free_to_vertex;  // size
  std::vector<int> vertex_to_free;  // #V, -1 for fixed vertices
  std::vector<double> area;         // #V vertex areas
  [[nodiscard]] std::size_t nonzeros() const { return columns.size(); }
};

NormalMatrix assemble_normal_matrix(const PlanarMesh& mesh, Energy energy, double beta);

/// Right-hand side for the free vertices, given facet slopes (#F by 2) and delta.
Eigen::VectorXd assemble_rhs(const NormalMatrix& system, const PlanarMesh& mesh, Energy energy,
                             const Points2& facet_slopes, double beta, double delta);

/// y = A x, parallel over rows.
void multiply(const NormalMatrix& a, const Eigen::VectorXd& x, Eigen::VectorXd& y);

}  // namespace basrelief::detail
