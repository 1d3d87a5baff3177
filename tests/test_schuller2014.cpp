// Schüller et al. 2014 (schuller2014.h): the digest's analytic tests (identity, scale, bounds),
// rays, depth order, the appearance error against linear compression, options and bad input.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>

#include "basrelief/io.h"
#include "basrelief/pipeline.h"
#include "basrelief/render.h"
#include "basrelief/schuller2014.h"

namespace br = basrelief;

namespace {

// A unit-radius sphere around `centre`.
br::ReliefMesh sphere_at(const Eigen::Vector3d& centre, double radius = 1, int segments = 32) {
  br::ReliefMesh m = br::uv_sphere(segments, segments / 2);
  for (Eigen::Index i = 0; i < m.vertices.rows(); ++i)
    m.vertices.row(i) = centre.transpose() + radius * m.vertices.row(i);
  return m;
}

// z = amplitude * sin(2 pi x) cos(pi y) + a tilt over [-1, 1]^2, n x n vertices: an open mesh.
br::ReliefMesh bumpy_plane(int n, double amplitude = 0.3) {
  br::ReliefMesh m;
  m.vertices.resize(n * n, 3);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const double x = -1 + 2.0 * c / (n - 1), y = -1 + 2.0 * r / (n - 1);
      m.vertices.row(r * n + c) << x, y,
          amplitude * std::sin(2 * M_PI * x) * std::cos(M_PI * y) + 0.2 * x;
    }
  m.triangles.resize(2 * (n - 1) * (n - 1), 3);
  int f = 0;
  for (int r = 0; r + 1 < n; ++r)
    for (int c = 0; c + 1 < n; ++c) {
      const int a = r * n + c, b = a + 1, d = a + n, e = d + 1;
      m.triangles.row(f++) << a, b, e;
      m.triangles.row(f++) << a, e, d;
    }
  return m;
}

double max_displacement(const br::Points3& a, const br::Points3& b) {
  return (a - b).rowwise().norm().maxCoeff();
}

// The sphere at distance 10 from the viewpoint at the origin, with bounds that hold its input.
br::AmsProblem perspective_sphere() {
  br::AmsProblem pb;
  pb.surface = sphere_at({0, 0, -10});
  pb.viewpoint = Eigen::Vector3d::Zero();
  const Eigen::Index n = pb.surface.vertices.rows();
  pb.lower.resize(n);
  pb.upper.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double l0 = pb.surface.vertices.row(i).norm();
    pb.lower[i] = l0 - 0.3;
    pb.upper[i] = l0 + 0.5;
  }
  pb.fixed = {{0, pb.surface.vertices.row(0).norm()}};
  return pb;
}

}  // namespace

TEST(Schuller2014, IdentityWhenTheBoundsHoldTheInput) {
  for (const bool perspective : {true, false}) {
    br::AmsProblem pb = perspective_sphere();
    if (!perspective) {
      pb.viewpoint.reset();
      pb.direction = Eigen::Vector3d(0.2, -0.1, -1);  // any direction
      const Eigen::Vector3d d = pb.direction.normalized();
      for (Eigen::Index i = 0; i < pb.surface.vertices.rows(); ++i) {
        const double l0 = pb.surface.vertices.row(i).dot(d);
        pb.lower[i] = l0 - 0.3;
        pb.upper[i] = l0 + 0.5;
      }
      pb.fixed = {{0, pb.surface.vertices.row(0).dot(d)}};
    }
    const br::AmsSolution s = br::solve_appearance_mimicking(pb);
    EXPECT_LE(max_displacement(s.vertices, pb.surface.vertices), 1e-8 * 10) << perspective;
    EXPECT_LE(s.energy, 1e-16);
  }
}

TEST(Schuller2014, FixingOneVertexAtCTimesItsDistanceScalesTheInputByCAboutTheViewpoint) {
  // The energy is blind to a global scale about the viewpoint: with wide bounds the optimum is
  // the input scaled by c, at zero energy. At two overall scales of the whole problem (1e-4 and
  // 1e4) the answer is the same relative to the size.
  for (const double c : {0.8, 1.3})
    for (const double unit : {1e-4, 1.0, 1e4}) {
      br::AmsProblem pb = perspective_sphere();
      pb.surface.vertices *= unit;
      pb.lower = Eigen::VectorXd::Zero(pb.lower.size());
      pb.upper = Eigen::VectorXd::Constant(pb.upper.size(), 100 * unit);
      pb.fixed = {{5, c * pb.surface.vertices.row(5).norm()}};
      const br::AmsSolution s = br::solve_appearance_mimicking(pb);
      EXPECT_LE(max_displacement(s.vertices, c * pb.surface.vertices), 1e-8 * 10 * unit)
          << "c " << c << " unit " << unit << " iterations " << s.iterations << " polished "
          << s.polished;
      // Zero up to rounding: the energy is unitless; the 0.05 slab of the bounds test costs
      // about 1e-1.
      EXPECT_LE(s.energy, 1e-8);
    }
}

TEST(Schuller2014, OrthographicFixingOneVertexShiftsTheInputAlongTheView) {
  br::AmsProblem pb;
  pb.surface = bumpy_plane(24);
  pb.direction = -Eigen::Vector3d::UnitZ();
  const double front = -pb.surface.vertices.col(2).maxCoeff();
  pb.fixed = {{3, -pb.surface.vertices(3, 2) + 0.7}};
  pb.lower = Eigen::VectorXd::Constant(pb.surface.vertices.rows(), front - 5);
  pb.upper = Eigen::VectorXd::Constant(pb.surface.vertices.rows(), front + 5);
  const br::AmsSolution s = br::solve_appearance_mimicking(pb);
  br::Points3 shifted = pb.surface.vertices;
  shifted.col(2).array() -= 0.7;
  EXPECT_LE(max_displacement(s.vertices, shifted), 1e-8);
}

TEST(Schuller2014, BoundsHoldExactlyAndVerticesStayOnTheirRays) {
  // The digest's bound-activity case: a unit sphere 10 from the viewpoint, a slab of 0.05.
  br::AmsProblem pb = perspective_sphere();
  const Eigen::Index n = pb.surface.vertices.rows();
  const Eigen::Vector3d axis = -Eigen::Vector3d::UnitZ();
  Eigen::Index nearest = 0;
  double front = 1e9;
  for (Eigen::Index i = 0; i < n; ++i)
    if (pb.surface.vertices.row(i).dot(axis) < front) {
      front = pb.surface.vertices.row(i).dot(axis);
      nearest = i;
    }
  for (Eigen::Index i = 0; i < n; ++i) {
    const double cosine = pb.surface.vertices.row(i).normalized().dot(axis);
    pb.lower[i] = front / cosine;
    pb.upper[i] = (front + 0.05) / cosine;
  }
  pb.lower[nearest] = pb.upper[nearest] = pb.surface.vertices.row(nearest).norm();
  pb.upper[nearest] += 0.05;
  pb.fixed = {{static_cast<int>(nearest), pb.surface.vertices.row(nearest).norm()}};
  const br::AmsSolution s = br::solve_appearance_mimicking(pb);
  for (Eigen::Index i = 0; i < n; ++i) {
    EXPECT_GE(s.lambda[i], pb.lower[i]) << i;
    EXPECT_LE(s.lambda[i], pb.upper[i]) << i;
    // On the ray: the output is lambda times the input's unit direction from the viewpoint.
    const Eigen::Vector3d in = pb.surface.vertices.row(i).transpose(),
                          out = s.vertices.row(i).transpose();
    EXPECT_LE(in.normalized().cross(out).norm(), 1e-12 * out.norm()) << i;
    EXPECT_NEAR(out.norm(), s.lambda[i], 1e-12 * s.lambda[i]);
  }
  EXPECT_GT(s.energy, 0);  // the slab is active: the input does not fit
}

TEST(Schuller2014, NormalsDeviateLessAsTheSlabGrowsAndLessThanLinearCompression) {
  // The view sees the bumpy plane from the front (orthographic); its depth range is about 1.
  const br::ReliefMesh plane = bumpy_plane(40);
  br::RenderOptions view;
  view.size = 256;
  const double range = plane.vertices.col(2).maxCoeff() - plane.vertices.col(2).minCoeff();
  double previous = 90;
  for (const double fraction : {0.1, 0.25, 0.5}) {
    br::Schuller2014Options o;
    // The slab in pixels of the 256 px view: the plane spans 2 units over 0.9 * 256 px.
    const double pixel = 2.0 / (0.9 * 256);
    o.height = fraction * range / pixel;
    const br::Schuller2014Result r = br::schuller2014(plane, view, o);
    EXPECT_TRUE(r.solution.converged || r.solution.polished);
    // The bounds, as depth along the view: within [front, front + thickness].
    const double top = plane.vertices.col(2).maxCoeff();
    EXPECT_NEAR(r.thickness, fraction * range, 1e-9);
    // lambda holds its bounds exactly (BoundsHoldExactly...); the coordinates, v^0 + (lambda -
    // lambda^0) d, to rounding.
    for (Eigen::Index i = 0; i < plane.vertices.rows(); ++i) {
      EXPECT_LE(r.deformed.vertices(i, 2), top + 1e-14);
      EXPECT_GE(r.deformed.vertices(i, 2), top - r.thickness - 1e-14);
      EXPECT_EQ(r.deformed.vertices(i, 0), plane.vertices(i, 0));  // on its ray, exactly
      EXPECT_EQ(r.deformed.vertices(i, 1), plane.vertices(i, 1));
    }
    // Linear compression into the same slab: the baseline the method must beat.
    br::ReliefMesh linear = plane;
    linear.vertices.col(2) = (plane.vertices.col(2).array() - top) * fraction + top;
    // A slab that holds the input: the identity, no deviation (the measure's zero).
    br::Schuller2014Options thick;
    thick.height = 10 * range / pixel;
    const br::Schuller2014Result r_linear = br::schuller2014(linear, view, thick);
    EXPECT_LE(r_linear.mean_normal_deviation_deg, 1e-6);
    // Appearance error of the linear compression, measured the same way.
    auto deviation = [&](const br::Points3& out) {
      double sum = 0, weight = 0;
      for (Eigen::Index f = 0; f < plane.triangles.rows(); ++f) {
        auto normal = [&](const br::Points3& v) {
          const Eigen::Vector3d a = v.row(plane.triangles(f, 0)).transpose(),
                                b = v.row(plane.triangles(f, 1)).transpose(),
                                c = v.row(plane.triangles(f, 2)).transpose();
          return Eigen::Vector3d((b - a).cross(c - a).normalized());
        };
        sum += std::acos(std::clamp(normal(plane.vertices).dot(normal(out)), -1.0, 1.0));
        weight += 1;
      }
      return sum / weight * 180 / M_PI;
    };
    const double ams = deviation(r.deformed.vertices), lin = deviation(linear.vertices);
    // Measured: 31.4 against 36.5 degrees at a tenth of the depth, 20.0 against 28.5 at a
    // quarter, 8.2 against 16.7 at a half.
    EXPECT_LT(ams, (fraction < 0.2 ? 0.95 : 0.8) * lin) << "fraction " << fraction;
    EXPECT_LT(r.mean_normal_deviation_deg, previous) << "fraction " << fraction;
    previous = r.mean_normal_deviation_deg;
    std::printf(
        "slab %.2f of the depth: mean normal deviation %.2f deg (vertices %.2f), linear "
        "%.2f deg; %d iterations, polished %d\n",
        fraction, ams, r.mean_normal_deviation_deg, lin, r.solution.iterations,
        r.solution.polished);
  }
}

TEST(Schuller2014, DepthOrderKeepsAnOccluderInFront) {
  // A small plate 2 units in front of a large one; the slab is 0.2 thick: without the order
  // rows nothing stops the small plate from sinking behind the large one's surface.
  br::ReliefMesh back = bumpy_plane(20, 0.05), small = bumpy_plane(8, 0.0);
  small.vertices *= 0.3;
  small.vertices.col(2).array() += 2.0;
  br::ReliefMesh scene;
  scene.vertices.resize(back.vertices.rows() + small.vertices.rows(), 3);
  scene.vertices << back.vertices, small.vertices;
  scene.triangles.resize(back.triangles.rows() + small.triangles.rows(), 3);
  scene.triangles << back.triangles,
      small.triangles.array() + static_cast<int>(back.vertices.rows());
  br::RenderOptions view;
  view.size = 128;
  br::Schuller2014Options o;
  o.height = 0.2 / (2.0 / (0.9 * 128));
  const br::Schuller2014Result r = br::schuller2014(scene, view, o);
  EXPECT_GT(r.order_constraints, 0u);
  EXPECT_LT(r.visible_vertices, static_cast<std::size_t>(scene.vertices.rows()));
  // To ADMM's tolerance (1e-5 of the scene's bounding radius, 1.5).
  EXPECT_LE(r.solution.order_violation, 2e-5);
  // Every back vertex the small plate hid stays behind it: the small plate's deformed surface
  // over the vertex (its 8 x 8 grid over [-0.3, 0.3]^2, interpolated on its own triangles).
  const Eigen::Index offset = back.vertices.rows();
  auto small_z = [&](double x, double y) {
    const double h = 0.6 / 7;
    const int c = std::clamp(static_cast<int>((x + 0.3) / h), 0, 6),
              rr = std::clamp(static_cast<int>((y + 0.3) / h), 0, 6);
    const double s = (x + 0.3) / h - c, t = (y + 0.3) / h - rr;
    auto z = [&](int row, int col) { return r.deformed.vertices(offset + row * 8 + col, 2); };
    const double za = z(rr, c), zb = z(rr, c + 1), zd = z(rr + 1, c), ze = z(rr + 1, c + 1);
    return s >= t ? za + s * (zb - za) + t * (ze - zb) : za + t * (zd - za) + s * (ze - zd);
  };
  int hidden = 0;
  for (Eigen::Index i = 0; i < offset; ++i)
    if (std::abs(back.vertices(i, 0)) < 0.29 && std::abs(back.vertices(i, 1)) < 0.29) {
      ++hidden;
      EXPECT_LT(r.deformed.vertices(i, 2), small_z(back.vertices(i, 0), back.vertices(i, 1))) << i;
    }
  EXPECT_GT(hidden, 4);
}

TEST(Schuller2014, RefusesBadProblemsNamingTheParameter) {
  auto parameter_of = [](const br::AmsProblem& pb) {
    try {
      br::solve_appearance_mimicking(pb);
    } catch (const br::InvalidInputError& e) {
      return e.parameter();
    }
    return std::string("none");
  };
  br::AmsProblem pb = perspective_sphere();
  br::AmsProblem p = pb;
  p.fixed.clear();
  EXPECT_EQ(parameter_of(p), "fixed");
  p = pb;
  p.fixed = {{0, 1e9}};
  EXPECT_EQ(parameter_of(p), "fixed");
  p = pb;
  p.lower[3] = p.upper[3] + 1;
  EXPECT_EQ(parameter_of(p), "lower");
  p = pb;
  p.weights = Eigen::VectorXd::Constant(2, 1.0);
  EXPECT_EQ(parameter_of(p), "weights");
  p = pb;
  p.viewpoint = pb.surface.vertices.row(7).transpose();
  EXPECT_EQ(parameter_of(p), "viewpoint");
  p = pb;
  p.surface.triangles(0, 0) = 100000;
  EXPECT_EQ(parameter_of(p), "surface");

  auto option_of = [](br::Schuller2014Options o) {
    try {
      br::validate(o);
    } catch (const br::InvalidInputError& e) {
      return e.parameter();
    }
    return std::string("none");
  };
  br::Schuller2014Options o;
  EXPECT_EQ(option_of(o), "none");
  o.height = -1;
  EXPECT_EQ(option_of(o), "schuller.height");
  o = {};
  o.view_distance = 0.5;
  EXPECT_EQ(option_of(o), "schuller.view_distance");
  o = {};
  o.occluded_weight = 2;
  EXPECT_EQ(option_of(o), "schuller.occluded_weight");
  o = {};
  o.solver.tolerance = 0;
  EXPECT_EQ(option_of(o), "schuller.solver.tolerance");
}

TEST(Schuller2014, MakeReliefOfAModelHasTheRequestedHeightAndAppearance) {
  const br::ReliefMesh plane = bumpy_plane(40);
  br::RenderOptions view;
  view.size = 128;
  br::ReliefOptions o;
  o.method = br::Method::Schuller2014;
  o.mesh = br::MeshMode::Full;
  o.scale.width_mm = 100;
  o.scale.height = 5;
  o.measure_appearance = true;
  const br::ReliefResult r = br::make_relief(plane, view, o);
  ASSERT_EQ(r.levels.size(), 1u);
  const br::ReliefLevel& level = r.levels[0];
  EXPECT_EQ(r.method, br::Method::Schuller2014);
  EXPECT_NEAR(level.z_max, 5, 1e-9);
  ASSERT_TRUE(level.appearance.has_value());
  EXPECT_GT(level.appearance->pixels, 0u);
  std::printf("make_relief: appearance error mean %.2f median %.2f deg\n", level.appearance->mean,
              level.appearance->median);
  // A depth image is refused for this method, with the parameter named.
  br::DepthImage depth;
  depth.width = depth.height = 4;
  depth.heights.assign(16, 1.0f);
  depth.foreground.assign(16, 1);
  try {
    br::make_relief(depth, o);
    ADD_FAILURE() << "no error";
  } catch (const br::InvalidInputError& e) {
    EXPECT_EQ(e.parameter(), "method");
  }
}

TEST(Schuller2014, SharedModelsDeformWithinTheSlab) {
  const std::filesystem::path model =
      std::filesystem::path(BASRELIEF_DATA_DIR) / "models" / "feline.obj";
  if (!std::filesystem::exists(model)) GTEST_SKIP() << "../shared/data/models is not there";
  const br::ReliefMesh mesh = br::read_mesh(model.string());
  br::RenderOptions view;
  view.size = 512;
  const br::Schuller2014Result r = br::schuller2014(mesh, view, {});
  EXPECT_TRUE(r.solution.converged || r.solution.polished);
  const br::ViewFrame frame = br::view_frame(view);
  double front = 1e300;
  for (Eigen::Index i = 0; i < mesh.vertices.rows(); ++i)
    front = std::min(front, -mesh.vertices.row(i).dot(frame.back));
  for (Eigen::Index i = 0; i < mesh.vertices.rows(); ++i) {
    const double d = -r.deformed.vertices.row(i).dot(frame.back);
    EXPECT_GE(d, front - 1e-9 * std::abs(front) - 1e-12);
    EXPECT_LE(d, front + r.thickness + 1e-9 * std::abs(front) + 1e-12);
  }
  EXPECT_LT(r.mean_normal_deviation_deg, 30);
  std::printf(
      "feline: %zu vertices, %zu visible, %zu order rows, %d iterations, polished %d, "
      "normal deviation %.2f deg, %.2f s visibility, %.2f s setup, %.2f s factor, %.2f s "
      "iterate\n",
      static_cast<std::size_t>(mesh.vertices.rows()), r.visible_vertices, r.order_constraints,
      r.solution.iterations, r.solution.polished, r.mean_normal_deviation_deg, r.visibility_seconds,
      r.solution.setup_seconds, r.solution.factor_seconds, r.solution.iterate_seconds);
}
