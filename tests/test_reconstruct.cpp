// Local shaping + global blending on analytic normal images with known heights.
#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/Dense>
#include <Eigen/SparseCholesky>
#include <filesystem>
#include <iostream>
#include <map>
#include <random>
#include <tuple>

#include "basrelief/features.h"
#include "basrelief/io.h"
#include "basrelief/reconstruct.h"
#include "basrelief/render.h"
#include "basrelief/sampling.h"
#include "reconstruct/assembly.h"
#include "reconstruct/multigrid.h"
#include "reconstruct/sparse_ldlt.h"
#include "test_helpers.h"

namespace br = basrelief;
using br::testing::range_of;
using br::testing::rms_difference;

namespace {

std::vector<double> to_vector(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

// Heights at the pixel centres (plaque grid mesh: vertex i is pixel i).
std::vector<double> solve_grid(const br::NormalImage& image, const br::ReliefParams& params,
                               br::GridDiagonal diagonal = br::GridDiagonal::Rising,
                               br::SolveReport* report = nullptr) {
  br::GridMeshOptions options;
  options.diagonal = diagonal;
  const br::PlanarMesh mesh = br::full_grid_mesh(image, options);
  return to_vector(br::reconstruct_heights(mesh, params, report));
}

br::ReliefParams integration(br::Energy energy = br::Energy::Paper) {
  br::ReliefParams p;
  p.beta = 0;
  p.delta = 0;
  p.energy = energy;
  return p;
}

// Relative RMS error of a beta = 0 reconstruction against the analytic heights. Without any
// background the gauge is free, so the mean difference is removed first.
double integration_error(const br::AnalyticSurface& surface, int size, br::Energy energy) {
  const br::NormalImage image = br::render_analytic_normals(surface, size, size);
  std::vector<double> z = solve_grid(image, integration(energy));
  const std::vector<double> truth = br::analytic_heights(surface, size, size);
  const bool any_background =
      std::find(image.foreground.begin(), image.foreground.end(), 0) != image.foreground.end();
  if (!any_background) {
    double shift = 0;
    for (std::size_t i = 0; i < z.size(); ++i) shift += truth[i] - z[i];
    shift /= static_cast<double>(z.size());
    for (double& v : z) v += shift;
  }
  return rms_difference(z, truth) / range_of(truth);
}

struct Scene {
  const char* name;
  br::AnalyticSurface (*make)();
};

const Scene kScenes[] = {
    {"sine", [] { return br::sine_patch(); }},
    {"cap", [] { return br::spherical_cap(); }},
    {"gaussian", [] { return br::gaussian_bump(); }},
    {"pyramid", [] { return br::pyramid(); }},
};

}  // namespace

TEST(Reconstruct, IntegrationRecoversAnalyticHeightsWithinOnePercent) {
  for (const Scene& scene : kScenes) {
    for (br::Energy energy : {br::Energy::Paper, br::Energy::Gradient}) {
      const double error = integration_error(scene.make(), 256, energy);
      std::cout << scene.name << (energy == br::Energy::Paper ? " paper" : " gradient")
                << ": RMS error " << 100 * error << "% of the height range\n";
      EXPECT_LT(error, 0.01) << scene.name << " energy " << static_cast<int>(energy);
    }
  }
}

TEST(Reconstruct, IntegrationErrorShrinksUnderRefinement) {
  for (const Scene& scene : kScenes) {
    const double coarse = integration_error(scene.make(), 64, br::Energy::Paper);
    const double medium = integration_error(scene.make(), 128, br::Energy::Paper);
    const double fine = integration_error(scene.make(), 256, br::Energy::Paper);
    EXPECT_LT(medium, coarse) << scene.name;
    EXPECT_LT(fine, medium) << scene.name;
  }
}

TEST(Reconstruct, BackgroundVerticesAreExactlyZero) {
  const br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 64, 64);
  br::ReliefParams params;  // beta 0.1, delta 15: heights pulled up, background must stay
  const std::vector<double> z = solve_grid(image, params);
  for (std::size_t i = 0; i < z.size(); ++i)
    if (!image.foreground[i]) {
      ASSERT_EQ(z[i], 0.0);
    }
}

// The solve must minimise the energy as written in METHOD.md. The energy is quadratic, so its
// exact Hessian and gradient come from central differences of blending_energy(), which is coded
// from the definition and not from the assembly. A dense solve of that system is the reference.
TEST(Reconstruct, MatchesIndependentDenseSolveOnTinyGrid) {
  br::NormalImage image = br::render_analytic_normals(br::spherical_cap(0.5, 0.42), 7, 6);
  image.normals[image.index(3, 2)] = Eigen::Vector3f(0.3f, -0.2f, 0.93f).normalized();
  for (br::Energy energy : {br::Energy::Paper, br::Energy::Gradient}) {
    br::ReliefParams params;
    params.beta = 0.3;
    params.delta = 2.0;
    params.energy = energy;
    const br::PlanarMesh mesh = br::full_grid_mesh(image);
    const Eigen::VectorXd z = br::reconstruct_heights(mesh, params);

    std::vector<int> free;
    for (std::size_t v = 0; v < mesh.fixed.size(); ++v)
      if (!mesh.fixed[v]) free.push_back(static_cast<int>(v));
    const int n = static_cast<int>(free.size());
    ASSERT_GT(n, 4);
    auto energy_at = [&](const Eigen::VectorXd& x) {
      Eigen::VectorXd full = Eigen::VectorXd::Zero(mesh.vertices.rows());
      for (int i = 0; i < n; ++i) full[free[i]] = x[i];
      return br::blending_energy(mesh, params, full);
    };
    const double h = 0.5;
    const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(n);
    Eigen::MatrixXd hessian(n, n);
    Eigen::VectorXd gradient(n);
    for (int i = 0; i < n; ++i) {
      Eigen::VectorXd ei = Eigen::VectorXd::Zero(n);
      ei[i] = h;
      gradient[i] = (energy_at(x0 + ei) - energy_at(x0 - ei)) / (2 * h);
      for (int j = 0; j < n; ++j) {
        Eigen::VectorXd ej = Eigen::VectorXd::Zero(n);
        ej[j] = h;
        hessian(i, j) = (energy_at(x0 + ei + ej) - energy_at(x0 + ei - ej) -
                         energy_at(x0 - ei + ej) + energy_at(x0 - ei - ej)) /
                        (4 * h * h);
      }
    }
    const Eigen::VectorXd reference = hessian.ldlt().solve(-gradient);
    for (int i = 0; i < n; ++i)
      EXPECT_NEAR(z[free[i]], reference[i], 1e-6 * (1 + reference.cwiseAbs().maxCoeff()))
          << "energy " << static_cast<int>(energy) << " vertex " << free[i];
  }
}

TEST(Reconstruct, RaisingDeltaRaisesTheRelief) {
  const br::NormalImage image = br::render_analytic_normals(br::gaussian_bump(0.1, 0.1), 96, 96);
  br::NormalImage masked = image;
  for (int r = 0; r < 96; ++r)
    for (int c = 0; c < 96; ++c)
      if (std::hypot(c - 47.5, r - 47.5) > 40) masked.foreground[masked.index(c, r)] = 0;
  double previous = -1;
  for (double delta : {1.0, 6.0, 11.0, 16.0}) {
    br::ReliefParams params;
    params.beta = 0.1;
    params.delta = delta;
    const std::vector<double> z = solve_grid(masked, params);
    const double top = *std::max_element(z.begin(), z.end());
    EXPECT_GT(top, previous + 1.0) << "delta " << delta;
    previous = top;
  }
}

TEST(Reconstruct, RaisingBetaFlattensTheRelief) {
  // Flatness: spread of the heights over the object's interior (5+ px from the background).
  const int size = 128;
  const br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), size, size);
  std::vector<std::uint8_t> interior(image.pixel_count(), 0);
  for (int r = 0; r < size; ++r)
    for (int c = 0; c < size; ++c)
      interior[image.index(c, r)] = std::hypot(c + 0.5 - 64, r + 0.5 - 64) < 0.35 * size - 5;
  double previous = 1e300;
  for (double beta : {0.001, 0.01, 0.1, 1.0}) {
    br::ReliefParams params;
    params.beta = beta;
    params.delta = 15;
    const std::vector<double> z = solve_grid(image, params);
    double lo = 1e300, hi = -1e300;
    for (std::size_t i = 0; i < z.size(); ++i)
      if (interior[i]) {
        lo = std::min(lo, z[i]);
        hi = std::max(hi, z[i]);
      }
    EXPECT_LT(hi - lo, 0.8 * previous) << "beta " << beta;
    previous = hi - lo;
  }
}

TEST(Reconstruct, GradientEnergyIsIsotropicPaperEnergyIsNot) {
  const int size = 128;
  const auto surface = br::union_of({br::spherical_cap(), br::sine_patch(0.08, 0.05)});
  const br::NormalImage image = br::render_analytic_normals(surface, size, size);
  for (br::Energy energy : {br::Energy::Gradient, br::Energy::Paper}) {
    br::ReliefParams params;
    params.beta = 0.1;
    params.energy = energy;
    const std::vector<double> rising = solve_grid(image, params, br::GridDiagonal::Rising);
    const std::vector<double> falling = solve_grid(image, params, br::GridDiagonal::Falling);
    const double change = rms_difference(rising, falling) / range_of(rising);
    std::cout << (energy == br::Energy::Paper ? "paper" : "gradient")
              << ": flipping the diagonals changes the relief by " << 100 * change << "% RMS\n";
    if (energy == br::Energy::Gradient)
      EXPECT_LT(change, 0.001);
    else
      EXPECT_GT(change, 0.005);  // METHOD.md measured 4-7% on smooth scenes at 256 x 256
  }
}

TEST(Reconstruct, SolversAgree) {
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 160, 160);
  for (double beta : {0.0, 0.1}) {
    br::ReliefParams params;
    params.beta = beta;
    params.tolerance = 1e-10;
    std::vector<std::vector<double>> results;
    for (br::SolverKind kind :
         {br::SolverKind::Direct, br::SolverKind::Multigrid, br::SolverKind::Dct}) {
      params.solver = kind;
      br::SolveReport report;
      results.push_back(solve_grid(image, params, br::GridDiagonal::Rising, &report));
      EXPECT_FALSE(report.solver.empty());
    }
    const double range = range_of(results[0]);
    EXPECT_LT(rms_difference(results[0], results[1]), 1e-6 * range) << "multigrid, beta " << beta;
    EXPECT_LT(rms_difference(results[0], results[2]), 1e-6 * range) << "dct, beta " << beta;
  }
}

TEST(Reconstruct, NoBackgroundAndNoBetaFixesTheGauge) {
  const br::NormalImage image = br::render_analytic_normals(br::gaussian_bump(), 100, 100);
  ASSERT_TRUE(
      std::all_of(image.foreground.begin(), image.foreground.end(), [](auto f) { return f; }));
  for (br::SolverKind kind : {br::SolverKind::Direct, br::SolverKind::Multigrid}) {
    br::ReliefParams params = integration();
    params.solver = kind;
    const std::vector<double> z = solve_grid(image, params);
    EXPECT_NEAR(*std::min_element(z.begin(), z.end()), 0.0, 1e-9);
    const std::vector<double> truth = br::analytic_heights(br::gaussian_bump(), 100, 100);
    EXPECT_NEAR(range_of(z), range_of(truth), 0.02 * range_of(truth));
  }
}

TEST(Reconstruct, ResolveWithNewDeltaMatchesFreshSolve) {
  const br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 64, 64);
  const br::PlanarMesh mesh = br::full_grid_mesh(image);
  br::ReliefParams params;
  params.tolerance = 1e-11;
  br::BlendingSolver solver(mesh, params);
  const br::Points2 slopes = br::facet_target_slopes(mesh, params.max_slope);
  const Eigen::VectorXd first = solver.solve(slopes, 5.0);
  const Eigen::VectorXd second = solver.solve(slopes, 20.0);
  params.delta = 20.0;
  const Eigen::VectorXd fresh = br::reconstruct_heights(mesh, params);
  EXPECT_LT((second - fresh).cwiseAbs().maxCoeff(), 1e-8 * fresh.cwiseAbs().maxCoeff());
  EXPECT_GT(second.maxCoeff(), first.maxCoeff() + 1.0);
}

// Issue 14: a solver without its copy of the mesh, given the mesh and the slopes to solve, gives
// the heights of one with the copy, bit for bit, for the direct and the iterative routes; it
// refuses a solve without the mesh, and a mesh of another size.
TEST(Reconstruct, SolverWithoutMeshCopyGivesTheSameHeights) {
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 96, 80);
  const std::vector<float> rho =
      br::density_from_distance(br::feature_distance(br::detect_features(image)), 5.0 / 9);
  const br::PlanarMesh mesh = br::adaptive_mesh(image, rho);
  for (br::SolverKind kind : {br::SolverKind::Direct, br::SolverKind::Multigrid}) {
    br::ReliefParams params;
    params.solver = kind;
    params.tolerance = 1e-10;
    const br::Points2 slopes = br::facet_target_slopes(mesh, image, params.max_slope);
    br::BlendingSolver copying(mesh, params);
    const Eigen::VectorXd expected = copying.solve(slopes, params.delta);
    br::BlendingSolver lean(mesh, params, br::BlendingSolver::WithoutMeshCopy{});
    br::Points2 moved = slopes;
    const Eigen::VectorXd z = lean.solve(mesh, std::move(moved), params.delta);
    EXPECT_EQ(moved.rows(), 0);  // freed once the right-hand side was assembled
    EXPECT_TRUE(z == expected) << lean.report().solver;
    EXPECT_EQ(lean.report().solver, copying.report().solver);
    EXPECT_GT(z.maxCoeff(), 1.0);
    EXPECT_THROW(lean.solve(slopes, params.delta), br::InvalidInputError);
    br::PlanarMesh other = mesh;
    other.triangles.conservativeResize(mesh.triangles.rows() - 1, 3);
    EXPECT_THROW(
        lean.solve(other, br::Points2(slopes.topRows(other.triangles.rows())), params.delta),
        br::InvalidInputError);
    // The copying solver takes the mesh too.
    EXPECT_TRUE(copying.solve(mesh, br::Points2(slopes), params.delta) == expected);
  }
}

TEST(Reconstruct, NonConvergenceIsAnErrorNotNaN) {
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 200, 200);
  br::ReliefParams params;
  params.solver = br::SolverKind::Dct;
  params.beta = 0;
  params.max_iterations = 2;
  params.tolerance = 1e-14;
  EXPECT_THROW(solve_grid(image, params), br::SolverError);
}

TEST(Reconstruct, SlopesAreClampedAtSilhouettes) {
  br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 32, 32);
  for (int r = 12; r < 20; ++r)
    for (int c = 12; c < 20; ++c)
      image.normals[image.index(c, r)] = Eigen::Vector3f(0.9999f, 0.0f, 0.0141f).normalized();
  const br::PlanarMesh mesh = br::full_grid_mesh(image);
  const br::Points2 slopes = br::facet_target_slopes(mesh, 3.0);
  EXPECT_LE(slopes.rowwise().norm().maxCoeff(), 3.0 + 1e-12);
  EXPECT_GT(slopes.rowwise().norm().maxCoeff(), 2.9);
}

TEST(Reconstruct, PixelTargetsOnTheGridAreTheVertexAverage) {
  // On the pixel grid each facet covers exactly its own centroid, so the two targets agree.
  const br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 48, 40);
  for (bool cutout : {false, true}) {
    br::GridMeshOptions options;
    options.cutout = cutout;
    const br::PlanarMesh mesh = br::full_grid_mesh(image, options);
    const br::Points2 vertices = br::facet_target_slopes(mesh, 3.0);
    const br::Points2 pixels = br::facet_target_slopes(mesh, image, 3.0);
    ASSERT_EQ(pixels.rows(), vertices.rows());
    EXPECT_LT((pixels - vertices).cwiseAbs().maxCoeff(), 1e-12) << "cutout " << cutout;
    EXPECT_GT(vertices.cwiseAbs().maxCoeff(), 1.0);  // not a flat image
  }
}

TEST(Reconstruct, PixelTargetOfACoarseFacetIsTheMeanOfTheGridFacetsUnderIt) {
  // A slope that grows along x: g = (x / 20, 0) at each pixel, so the grid facet slopes are the
  // means of three pixels' and the big facet's target is their mean, known in closed form.
  const int w = 41, h = 21;
  br::NormalImage image;
  image.width = w;
  image.height = h;
  image.normals.resize(image.pixel_count());
  image.foreground.assign(image.pixel_count(), 1);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const double g = (c + 0.5) / 20.0;  // slope -n_x / n_z
      image.normals[image.index(c, r)] = Eigen::Vector3f(static_cast<float>(-g), 0, 1).normalized();
    }
  // Two triangles covering the rectangle between pixel centres (0.5, 0.5) and (40.5, 20.5).
  br::PlanarMesh mesh;
  mesh.vertices.resize(4, 2);
  mesh.vertices << 0.5, 0.5, 40.5, 0.5, 40.5, 20.5, 0.5, 20.5;
  mesh.triangles.resize(2, 3);
  mesh.triangles << 0, 1, 3, 1, 2, 3;  // split by the falling diagonal: no centroid lies on it
  mesh.normals.resize(4, 3);
  for (int v = 0; v < 4; ++v) {
    const double g = mesh.vertices(v, 0) / 20.0;
    mesh.normals.row(v) = Eigen::RowVector3d(-g, 0, 1).normalized();
  }
  mesh.fixed.assign(4, 0);
  const br::Points2 slopes = br::facet_target_slopes(mesh, image, 10.0);
  // Quad (u, v) of the 40 x 20 quads (u = column of its left pixels) has two grid facets: the
  // lower right one (pixels u, u + 1, u + 1; centroid u + 2/3, v + 1/3) and the upper left one
  // (u, u + 1, u; centroid u + 1/3, v + 2/3); each one's slope from its three pixels' normals.
  auto n = [](int c) { return Eigen::Vector3d(-(c + 0.5) / 20.0, 0, 1).normalized(); };
  auto slope = [](const Eigen::Vector3d& s) { return -s.x() / s.z(); };
  for (int f = 0; f < 2; ++f) {
    double sum = 0;
    int count = 0;
    for (int v = 0; v < 20; ++v)
      for (int u = 0; u < 40; ++u) {
        const double lower_right = slope(n(u) + n(u + 1) + n(u + 1)),
                     upper_left = slope(n(u) + n(u + 1) + n(u));
        for (const auto& [cx, cy, g] : {std::tuple{u + 2.0 / 3, v + 1.0 / 3, lower_right},
                                        std::tuple{u + 1.0 / 3, v + 2.0 / 3, upper_left}}) {
          // Facet 0 lies under the diagonal from (40, 0) to (0, 20).
          const bool lower_left = cx * 20.0 + cy * 40.0 < 800.0;
          if (lower_left != (f == 0)) continue;
          sum += g;
          ++count;
        }
      }
    EXPECT_NEAR(slopes(f, 0), sum / count, 1e-5) << "facet " << f;
    EXPECT_NEAR(slopes(f, 1), 0.0, 1e-6);
  }
  // The vertex average would say otherwise (its mean x is that of three corners).
  EXPECT_GT(std::abs(br::facet_target_slopes(mesh, 10.0)(0, 0) - slopes(0, 0)), 0.05);
}

TEST(Reconstruct, InvalidParametersAreRejected) {
  const br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 16, 16);
  const br::PlanarMesh mesh = br::full_grid_mesh(image);
  br::ReliefParams params;
  params.beta = -1;
  EXPECT_THROW(br::BlendingSolver(mesh, params), br::InvalidInputError);
  EXPECT_THROW(br::facet_target_slopes(mesh, 0.0), br::InvalidInputError);
}

TEST(Reconstruct, MultigridSolvesObjectsWithIsolatedPixels) {
  // Regression: the armadillo rendered at 256 px failed with "the coarsest level could not be
  // factorised" (exit 3). An object pixel alone on an odd lattice site interpolates from coarse
  // nodes that nothing else touches, so the Galerkin coarse matrix was singular. Here: a cap plus
  // isolated pixels on odd sites, solved by multigrid CG and by LDL^T.
  br::NormalImage image = br::render_analytic_normals(br::spherical_cap(0.45, 0.3), 200, 200);
  for (int k = 0; k < 6; ++k) {
    const int c = 171 + 4 * k, r = 11 + 6 * k;  // odd column and row, far from the cap
    image.foreground[image.index(c, r)] = 1;
    image.normals[image.index(c, r)] = Eigen::Vector3f(0.3f, 0.0f, 1.0f).normalized();
  }
  const br::PlanarMesh mesh = br::full_grid_mesh(image);
  br::ReliefParams params;
  params.solver = br::SolverKind::Multigrid;
  br::SolveReport report;
  const Eigen::VectorXd mg = br::reconstruct_heights(mesh, params, &report);
  EXPECT_EQ(report.solver, "cg-multigrid");
  EXPECT_LT(report.iterations, 30);
  params.solver = br::SolverKind::Direct;
  const Eigen::VectorXd direct = br::reconstruct_heights(mesh, params);
  EXPECT_LE((mg - direct).cwiseAbs().maxCoeff(), 1e-5 * direct.cwiseAbs().maxCoeff());
}

// The mesh-free full-resolution solve must give the mesh route's heights bit for bit: it gathers
// the same terms in the same order (grid_solve.cpp). Every energy, diagonal, cut-out or plaque,
// beta > 0 and beta = 0, a free gauge (no background) and isolated object pixels.
TEST(Reconstruct, GridSolveEqualsMeshSolveBitForBit) {
  br::NormalImage medallion = br::render_analytic_normals(br::medallion_scene(), 150, 131);
  br::NormalImage isolated = br::render_analytic_normals(br::spherical_cap(0.45, 0.3), 120, 111);
  for (int k = 0; k < 4; ++k) {
    const int c = 101 + 4 * k, r = 11 + 6 * k;
    isolated.foreground[isolated.index(c, r)] = 1;
    isolated.normals[isolated.index(c, r)] = Eigen::Vector3f(0.3f, 0.0f, 1.0f).normalized();
  }
  br::NormalImage no_background = br::render_analytic_normals(br::gaussian_bump(), 90, 97);
  int compared = 0;
  for (const br::NormalImage* image : {&medallion, &isolated, &no_background})
    for (br::Energy energy : {br::Energy::Gradient, br::Energy::Paper})
      for (br::GridDiagonal diagonal : {br::GridDiagonal::Rising, br::GridDiagonal::Falling})
        for (bool cutout : {false, true})
          for (double beta : {0.1, 0.0}) {
            br::ReliefParams params;
            params.energy = energy;
            params.beta = beta;
            params.solver = br::SolverKind::Multigrid;
            br::GridMeshOptions grid;
            grid.diagonal = diagonal;
            grid.cutout = cutout;
            const br::PlanarMesh mesh = br::full_grid_mesh(*image, grid);
            br::SolveReport mesh_report, grid_report;
            const Eigen::VectorXd z = br::reconstruct_heights(mesh, params, &mesh_report);
            const Eigen::VectorXd pixels =
                br::reconstruct_grid_heights(*image, params, grid, &grid_report);
            ASSERT_EQ(pixels.size(), static_cast<Eigen::Index>(image->pixel_count()));
            EXPECT_EQ(grid_report.solver, "cg-multigrid");
            EXPECT_EQ(grid_report.iterations, mesh_report.iterations);
            EXPECT_EQ(grid_report.nonzeros, mesh_report.nonzeros);
            int differing = 0;
            for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v) {
              const int c = static_cast<int>(mesh.vertices(v, 0));
              const int r = static_cast<int>(image->height - mesh.vertices(v, 1));
              differing += pixels[image->index(c, r)] != z[v];  // exact: the same operations
            }
            EXPECT_EQ(differing, 0)
                << "energy " << static_cast<int>(energy) << " diagonal "
                << static_cast<int>(diagonal) << " cutout " << cutout << " beta " << beta;
            ++compared;
          }
  EXPECT_EQ(compared, 48);
}

// The Galerkin product copies the rows it would compute the same way (multigrid.cpp): every
// level must still be P^T A P of the one above, bit for bit as the plain row-by-row product sums
// it (w_iI a_ij w_jJ over i in P^T's row I, j in A's row i, J in P's row j, in that order),
// which this test does with a map per row. On a cut-out object with isolated pixels and image
// borders, where rows of every kind occur.
TEST(Reconstruct, MultigridCoarseLevelsAreGalerkinProductsBitForBit) {
  br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 150, 131);
  for (int k = 0; k < 4; ++k) {
    const int c = 101 + 4 * k, r = 11 + 6 * k;
    image.foreground[image.index(c, r)] = 1;
    image.normals[image.index(c, r)] = Eigen::Vector3f(0.3f, 0.0f, 1.0f).normalized();
  }
  for (int c = 0; c < 150; ++c) image.foreground[image.index(c, 130)] = 1;  // the bottom border
  const br::PlanarMesh mesh = br::full_grid_mesh(image);  // the plaque: vertex i is pixel i
  const br::detail::NormalMatrix a =
      br::detail::assemble_normal_matrix(mesh, br::Energy::Gradient, 0.1);
  std::vector<int> site;
  for (int v : a.free_to_vertex) site.push_back((130 - v / 150) * 150 + v % 150);
  const br::detail::CsrRows view{a.size, a.size, a.row_start.data(), a.columns.data(),
                                 a.values.data()};
  const br::detail::MultigridPreconditioner mg(view, site, 150, 131);
  ASSERT_GE(mg.levels(), 3);
  for (int level = 0; level + 1 < mg.levels(); ++level) {
    const br::detail::Interpolation& p = mg.prolongation(level);
    const br::detail::CsrRows fine = mg.matrix(level), coarse = mg.matrix(level + 1);
    ASSERT_EQ(coarse.rows, p.cols);
    std::vector<std::vector<std::pair<int, double>>> pt(static_cast<std::size_t>(p.cols));
    for (int i = 0; i < p.rows; ++i)
      for (int k = p.start[i]; k < p.start[i + 1]; ++k)
        pt[p.columns[k]].emplace_back(i, p.values[k]);
    int differing = 0;
    for (int row = 0; row < p.cols; ++row) {
      std::map<int, double> sum;
      for (const auto& [i, wi] : pt[row])
        for (int f = fine.start[i]; f < fine.start[i + 1]; ++f) {
          const double v = wi * fine.values[f];
          const int j = fine.columns[f];
          for (int g = p.start[j]; g < p.start[j + 1]; ++g) sum[p.columns[g]] += v * p.values[g];
        }
      int k = coarse.start[row];
      differing += coarse.start[row + 1] - k != static_cast<int>(sum.size());
      for (const auto& [col, value] : sum) {
        if (k >= coarse.start[row + 1]) break;
        differing += coarse.columns[k] != col || coarse.values[k] != value;
        ++k;
      }
    }
    EXPECT_EQ(differing, 0) << "level " << level;
  }
}

// clamped_slope skips the floor's square root when n_z clears it (assembly.cpp): the slopes must
// be those of the formula with the floor always taken, bit for bit, also near and below it.
TEST(Reconstruct, ClampedSlopeEqualsTheFormulaWithTheFloor) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int differing = 0, checked = 0;
  for (int k = 0; k < 20000; ++k) {
    const double scale = std::pow(10.0, -12 + k % 14);  // n_z from 1e-12 to 10 of |n_xy|
    for (const Eigen::Vector3d& n :
         {Eigen::Vector3d(u(rng), u(rng), scale * u(rng)), Eigen::Vector3d(u(rng), u(rng), 0.0),
          Eigen::Vector3d(u(rng), u(rng), 2e-9 * (1 + u(rng)))}) {
      const double nz = std::max(n.z(), 1e-9 * n.norm() + 1e-300);
      Eigen::Vector2d g(-n.x() / nz, -n.y() / nz);
      if (g.norm() > 5.0) g *= 5.0 / g.norm();
      const Eigen::Vector2d got = br::detail::clamped_slope(n, 5.0);
      differing += got.x() != g.x() || got.y() != g.y();
      ++checked;
    }
  }
  EXPECT_EQ(differing, 0) << "of " << checked;
}

TEST(Reconstruct, DividerDividesExactly) {
  for (int d : {1, 2, 3, 7, 150, 875, 1023, 4097, 65535, 1048577, 2147483647}) {
    const br::detail::Divider by(d);
    for (long long q : {0LL, 1LL, 2LL, 3LL, 1000LL, 2147483647LL / d, 2147483647LL / d - 1})
      for (long long delta : {-1LL, 0LL, 1LL}) {
        const long long s = q * d + delta;
        if (s < 0 || s > 2147483647LL) continue;
        EXPECT_EQ(by(static_cast<int>(s)), static_cast<int>(s / d)) << s << " / " << d;
      }
  }
}

TEST(Reconstruct, GridSolveFallsBackToTheMeshForOtherSolvers) {
  const br::NormalImage image = br::render_analytic_normals(br::spherical_cap(), 40, 36);
  br::ReliefParams params;  // Auto: LDL^T on a system this small
  br::SolveReport report;
  const Eigen::VectorXd pixels = br::reconstruct_grid_heights(image, params, {}, &report);
  const Eigen::VectorXd z = br::reconstruct_heights(br::full_grid_mesh(image), params);
  EXPECT_EQ(report.solver, "ldlt");
  EXPECT_EQ(pixels, z);  // the plaque's vertex i is pixel i
  br::ReliefParams bad;
  bad.beta = -1;
  EXPECT_THROW(br::reconstruct_grid_heights(image, bad), br::InvalidInputError);
  br::NormalImage empty = image;
  std::fill(empty.foreground.begin(), empty.foreground.end(), std::uint8_t{0});
  EXPECT_THROW(br::reconstruct_grid_heights(empty, params), br::InvalidInputError);
}

// normals_read is the caller's moment to free the normals (the pipeline does, before the
// multigrid's set-up): it must come once, on both routes, and nothing may read the normals after
// it. The callback turns every normal sideways; read afterwards, they would change the heights.
TEST(Reconstruct, GridSolveReadsNoNormalAfterSayingSo) {
  for (br::SolverKind solver : {br::SolverKind::Multigrid, br::SolverKind::Direct})
    for (bool cutout : {false, true}) {
      const br::NormalImage original = br::render_analytic_normals(br::medallion_scene(), 120, 111);
      br::ReliefParams params;
      params.solver = solver;
      br::GridMeshOptions grid;
      grid.cutout = cutout;
      const Eigen::VectorXd expected = br::reconstruct_grid_heights(original, params, grid);
      br::NormalImage image = original;
      int calls = 0;
      const Eigen::VectorXd heights =
          br::reconstruct_grid_heights(image, params, grid, nullptr, {}, [&] {
            ++calls;
            std::fill(image.normals.begin(), image.normals.end(),
                      Eigen::Vector3f(0.6f, 0.0f, 0.8f));
          });
      EXPECT_EQ(calls, 1);
      EXPECT_TRUE(heights == expected)
          << "solver " << static_cast<int>(solver) << " cutout " << cutout;
    }
}

// The adaptive mesh of a real render at the pipeline's defaults (k = 5/9): the algebraic
// multigrid CG that Auto picks on large adaptive meshes must give the direct solve's heights
// within 1e-9 of their range (it replaced the LDL^T there; issue 14).
TEST(Reconstruct, AlgebraicMultigridMatchesDirectOnARealAdaptiveMesh) {
  const std::string path = std::string(BASRELIEF_DATA_DIR) + "/models/armadillo.obj";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " is not there";
  br::RenderOptions render;
  render.size = 2048;
  const br::NormalImage image = br::render_model(br::read_mesh(path), render).image;
  const std::vector<float> rho =
      br::density_from_distance(br::feature_distance(br::detect_features(image)), 5.0 / 9.0);
  const br::PlanarMesh mesh = br::adaptive_mesh(image, rho);
  ASSERT_GT(mesh.vertices.rows(), 400000);  // above Auto's threshold
  br::ReliefParams params;
  const br::Points2 slopes = br::facet_target_slopes(mesh, image, params.max_slope);
  params.solver = br::SolverKind::Direct;
  br::BlendingSolver direct(mesh, params);
  const Eigen::VectorXd reference = direct.solve(slopes, params.delta);
  EXPECT_EQ(direct.report().solver, "ldlt");
  const double range = reference.maxCoeff() - reference.minCoeff();
  params.solver = br::SolverKind::Auto;
  br::BlendingSolver solver(mesh, params);
  const Eigen::VectorXd z = solver.solve(slopes, params.delta);
  EXPECT_EQ(solver.report().solver, "cg-amg");
  std::cerr << "iterations " << solver.report().iterations << " residual "
            << solver.report().relative_residual << " max diff / range "
            << (z - reference).cwiseAbs().maxCoeff() / range << "\n";
  EXPECT_LT((z - reference).cwiseAbs().maxCoeff(), 1e-9 * range);
  // The same heights to the last bit on one thread (the smoother's blocks and the products'
  // rows do not depend on the number of threads).
  const int before = omp_get_max_threads();
  omp_set_num_threads(1);
  br::BlendingSolver single(mesh, params);
  const Eigen::VectorXd z1 = single.solve(slopes, params.delta);
  omp_set_num_threads(before);
  EXPECT_TRUE(z1 == z) << "threads: " << before;
  // A re-solve starts from the last heights: the same right-hand side needs no iteration.
  EXPECT_TRUE(solver.solve(slopes, params.delta) == z);
  EXPECT_EQ(solver.report().iterations, 0);
  // A second right-hand side reuses the hierarchy, as the factorisation was reused.
  const Eigen::VectorXd z2 = solver.solve(slopes, 2 * params.delta);
  const Eigen::VectorXd reference2 = direct.solve(slopes, 2 * params.delta);
  EXPECT_LT((z2 - reference2).cwiseAbs().maxCoeff(), 1e-9 * range);
  std::cerr << "re-solve iterations " << solver.report().iterations << "\n";
}

namespace {

// A symmetric positive definite matrix on a w x h grid graph (random positive edge weights,
// a positive diagonal excess), in full compressed rows, columns sorted.
struct SparseSystem {
  int n = 0;
  std::vector<int> start, column;
  std::vector<double> value;
  br::detail::CsrView view() const { return {n, n, start.data(), column.data(), value.data()}; }
  Eigen::VectorXd multiply(const Eigen::VectorXd& x) const {
    Eigen::VectorXd y = Eigen::VectorXd::Zero(n);
    for (int i = 0; i < n; ++i)
      for (int p = start[i]; p < start[i + 1]; ++p) y[i] += value[p] * x[column[p]];
    return y;
  }
};

SparseSystem grid_system(int w, int h, double excess, unsigned seed) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> weight(0.5, 2.0);
  const int n = w * h;
  std::vector<std::map<int, double>> rows(n);
  auto edge = [&](int a, int b) {
    const double c = weight(random);
    rows[a][b] -= c;
    rows[b][a] -= c;
    rows[a][a] += c;
    rows[b][b] += c;
  };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      if (x + 1 < w) edge(y * w + x, y * w + x + 1);
      if (y + 1 < h) edge(y * w + x, (y + 1) * w + x);
      if (x + 1 < w && y + 1 < h) edge(y * w + x, (y + 1) * w + x + 1);
    }
  SparseSystem s;
  s.n = n;
  s.start.push_back(0);
  for (int i = 0; i < n; ++i) {
    rows[i][i] += excess * (1 + i % 3);
    for (const auto& [j, v] : rows[i]) {
      s.column.push_back(j);
      s.value.push_back(v);
    }
    s.start.push_back(static_cast<int>(s.column.size()));
  }
  return s;
}

}  // namespace

// The factorisation of the adaptive meshes' systems (AMD ordering, up-looking LDL^T, two
// subtrees on two threads) against a known solution and a dense solve.
TEST(Reconstruct, SparseLdltSolvesKnownSystems) {
  // Small: against Eigen's dense LDL^T of the same matrix.
  {
    const SparseSystem s = grid_system(7, 5, 0.01, 1);
    Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(s.n, s.n);
    for (int i = 0; i < s.n; ++i)
      for (int p = s.start[i]; p < s.start[i + 1]; ++p) dense(i, s.column[p]) = s.value[p];
    Eigen::VectorXd b(s.n);
    for (int i = 0; i < s.n; ++i) b[i] = std::sin(1.0 + i);
    const Eigen::VectorXd expected = dense.ldlt().solve(b);
    const br::detail::SparseLdlt ldlt(s.view(), 0.0, false);
    EXPECT_LT((ldlt.solve(b) - expected).cwiseAbs().maxCoeff(),
              1e-10 * expected.cwiseAbs().maxCoeff());
    EXPECT_GT(ldlt.factor_nonzeros(), 0u);
  }
  // Large enough for the two-thread split: a known x, b = A x; one and two threads bit for bit.
  const SparseSystem s = grid_system(160, 150, 1e-4, 2);
  Eigen::VectorXd x(s.n);
  for (int i = 0; i < s.n; ++i) x[i] = std::cos(0.01 * i) + 0.001 * (i % 17);
  const Eigen::VectorXd b = s.multiply(x);
  const br::detail::SparseLdlt one(s.view(), 0.0, false);
  const br::detail::SparseLdlt two(s.view(), 0.0, true);
  EXPECT_EQ(one.parallel_share(), 0.0);
  EXPECT_GT(two.parallel_share(), 0.2);  // the split was found and used
  const Eigen::VectorXd z1 = one.solve(b), z2 = two.solve(b);
  const double range = x.maxCoeff() - x.minCoeff();
  EXPECT_LT((z1 - x).cwiseAbs().maxCoeff(), 1e-9 * range);
  EXPECT_TRUE(z1 == z2);
}

// The shift of the first diagonal entry makes a Laplacian (constants in its null space)
// definite; and a zero pivot is a SolverError, not garbage.
TEST(Reconstruct, SparseLdltShiftAndSingularMatrix) {
  SparseSystem s = grid_system(30, 20, 0.0, 3);  // a weighted Laplacian: singular
  Eigen::VectorXd x(s.n);
  for (int i = 0; i < s.n; ++i) x[i] = std::sin(0.05 * i);
  x[0] = 0;  // the shifted system's solution for b = A x has z_0 = 0 when x_0 = 0
  const Eigen::VectorXd b = s.multiply(x);
  const br::detail::SparseLdlt shifted(s.view(), 1.0, true);
  EXPECT_LT((shifted.solve(b) - x).cwiseAbs().maxCoeff(), 1e-9);
  // [[1, 1], [1, 1]]: the second pivot is exactly 0.
  const std::vector<int> start{0, 2, 4}, column{0, 1, 0, 1};
  const std::vector<double> value{1, 1, 1, 1};
  EXPECT_THROW(
      br::detail::SparseLdlt({2, 2, start.data(), column.data(), value.data()}, 0.0, false),
      br::SolverError);
}

// The armadillo's adaptive mesh at 1024 px and k = 5/9 (the size issue 14 times, 120k unknowns):
// the direct solve's heights against Eigen's SimplicialLDLT (which the factorisation replaced)
// within 1e-9 of their range, the same on one and two threads to the last bit.
TEST(Reconstruct, SparseLdltMatchesEigenOnARealAdaptiveMesh) {
  const std::string path = std::string(BASRELIEF_DATA_DIR) + "/models/armadillo.obj";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " is not there";
  br::RenderOptions render;
  render.size = 1024;
  const br::NormalImage image = br::render_model(br::read_mesh(path), render).image;
  const std::vector<float> rho =
      br::density_from_distance(br::feature_distance(br::detect_features(image)), 5.0 / 9.0);
  const br::PlanarMesh mesh = br::adaptive_mesh(image, rho);
  br::ReliefParams params;
  const br::Points2 slopes = br::facet_target_slopes(mesh, image, params.max_slope);
  br::BlendingSolver solver(mesh, params);  // Auto: the LDL^T below 300k unknowns
  EXPECT_EQ(solver.report().solver, "ldlt");
  EXPECT_GT(solver.report().unknowns, 100000u);
  const Eigen::VectorXd z = solver.solve(slopes, params.delta);

  const br::detail::NormalMatrix a =
      br::detail::assemble_normal_matrix(mesh, params.energy, params.beta);
  const Eigen::Map<const Eigen::SparseMatrix<double>> map(
      a.size, a.size, static_cast<Eigen::Index>(a.nonzeros()), a.row_start.data(), a.columns.data(),
      a.values.data());
  const Eigen::SparseMatrix<double> copy = map;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> eigen(copy);
  ASSERT_EQ(eigen.info(), Eigen::Success);
  const Eigen::VectorXd b =
      br::detail::assemble_rhs(a, mesh, params.energy, slopes, params.beta, params.delta);
  const Eigen::VectorXd x = eigen.solve(b);
  Eigen::VectorXd reference = Eigen::VectorXd::Zero(mesh.vertices.rows());
  for (int i = 0; i < a.size; ++i) reference[a.free_to_vertex[i]] = x[i];
  const double range = reference.maxCoeff() - reference.minCoeff();
  std::cerr << "max diff / range " << (z - reference).cwiseAbs().maxCoeff() / range << "\n";
  EXPECT_LT((z - reference).cwiseAbs().maxCoeff(), 1e-9 * range);

  const br::detail::SparseLdlt two(
      {a.size, a.size, a.row_start.data(), a.columns.data(), a.values.data()}, 0.0, true);
  EXPECT_GT(two.parallel_share(), 0.2);
  const int before = omp_get_max_threads();
  omp_set_num_threads(1);
  br::BlendingSolver single(mesh, params);
  const Eigen::VectorXd z1 = single.solve(slopes, params.delta);
  omp_set_num_threads(before);
  EXPECT_TRUE(z1 == z) << "threads: " << before;
}
