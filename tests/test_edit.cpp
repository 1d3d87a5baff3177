// Brush strokes on normal images (edit.h): analytic slopes of the raise bump, exact inverses
// (raise then lower, erase then restore), locality, and the relief a session solves from them.

#include <gtest/gtest.h>

#include <cmath>

#include "basrelief/edit.h"
#include "basrelief/pipeline.h"

namespace br = basrelief;

namespace {

// A size x size image whose object is everything but a 2-pixel frame, with normal n.
br::NormalImage plate(int size, const Eigen::Vector3f& n = Eigen::Vector3f(0, 0, 1)) {
  br::NormalImage image;
  image.width = image.height = size;
  image.normals.assign(image.pixel_count(), Eigen::Vector3f(0, 0, 1));
  image.foreground.assign(image.pixel_count(), 0);
  for (int r = 2; r < size - 2; ++r)
    for (int c = 2; c < size - 2; ++c) {
      image.foreground[image.index(c, r)] = 1;
      image.normals[image.index(c, r)] = n.normalized();
    }
  return image;
}

br::Stroke dab(br::Brush brush, double x, double y, double radius, double strength = 0.5) {
  br::Stroke s;
  s.brush = brush;
  s.points = {Eigen::Vector2d(x, y)};
  s.radius = radius;
  s.strength = strength;
  return s;
}

// Slopes (dz/dx, dz/dy), y up, of a normal.
Eigen::Vector2d slope(const Eigen::Vector3f& n) { return {-n.x() / n.z(), -n.y() / n.z()}; }

TEST(Edit, BrushWeightFallsFromOneToZeroAtTheRadius) {
  EXPECT_DOUBLE_EQ(br::brush_weight(0, 5), 1);
  EXPECT_DOUBLE_EQ(br::brush_weight(5, 5), 0);
  EXPECT_DOUBLE_EQ(br::brush_weight(9, 5), 0);
  EXPECT_DOUBLE_EQ(br::brush_weight(2.5, 5), 0.75 * 0.75);
  for (double d = 0; d < 5; d += 0.25)
    EXPECT_GE(br::brush_weight(d, 5), br::brush_weight(d + 0.25, 5));
}

TEST(Edit, RaiseAddsTheSlopesOfTheBump) {
  br::NormalImage image = plate(64);
  const double radius = 12, strength = 0.5, amplitude = strength * radius;
  const br::PixelBox box =
      br::apply_stroke(image, dab(br::Brush::Raise, 32.5, 32.5, radius, strength));
  EXPECT_FALSE(box.empty());
  for (int r = 2; r < 62; ++r)
    for (int c = 2; c < 62; ++c) {
      // Pixel (c, r)'s offset from the dab, in the plane (y up).
      const double dx = c + 0.5 - 32.5, dy = -(r + 0.5 - 32.5);
      const double d = std::hypot(dx, dy);
      Eigen::Vector2d expected(0, 0);
      if (d < radius) {
        const double g = -4 * amplitude * (1 - (d / radius) * (d / radius)) / (radius * radius);
        expected = {g * dx, g * dy};
      }
      const Eigen::Vector2d got = slope(image.normals[image.index(c, r)]);
      EXPECT_NEAR(got.x(), expected.x(), 1e-5) << c << "," << r;
      EXPECT_NEAR(got.y(), expected.y(), 1e-5) << c << "," << r;
      EXPECT_NEAR(image.normals[image.index(c, r)].norm(), 1, 1e-6);
    }
  // The slopes point down and away from the dab: a bump.
  EXPECT_LT(slope(image.normals[image.index(40, 32)]).x(), 0);
  EXPECT_GT(slope(image.normals[image.index(24, 32)]).x(), 0);
  EXPECT_LT(slope(image.normals[image.index(32, 24)]).y(), 0);  // above: y up, sloping down
}

TEST(Edit, LowerUndoesRaiseAndLeavesFarPixelsBitwiseAlone) {
  const br::NormalImage original = plate(80, Eigen::Vector3f(0.2f, -0.1f, 1));
  br::NormalImage image = original;
  br::Stroke s = dab(br::Brush::Raise, 30, 40, 10, 0.6);
  s.points.emplace_back(50, 44);
  br::apply_stroke(image, s);
  s.brush = br::Brush::Lower;
  br::apply_stroke(image, s);
  for (std::size_t i = 0; i < image.pixel_count(); ++i)
    EXPECT_NEAR((image.normals[i] - original.normals[i]).norm(), 0, 1e-6) << i;
  // Pixels 10 px or more from the segment are untouched, to the bit.
  image = original;
  s.brush = br::Brush::Raise;
  br::apply_stroke(image, s);
  for (int r = 0; r < 80; ++r)
    for (int c = 0; c < 80; ++c) {
      const Eigen::Vector2d p(c + 0.5, r + 0.5), a(30, 40), b(50, 44);
      const double t = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
      if ((p - (a + t * (b - a))).norm() >= 10)
        EXPECT_EQ(image.normals[image.index(c, r)], original.normals[original.index(c, r)]);
    }
  EXPECT_EQ(image.foreground, original.foreground);
}

TEST(Edit, FlattenTurnsNormalsUp) {
  br::NormalImage image = plate(40, Eigen::Vector3f(0.5f, 0.3f, 1));
  br::apply_stroke(image, dab(br::Brush::Flatten, 20.5, 20.5, 6, 1));
  EXPECT_NEAR((image.normals[image.index(20, 20)] - Eigen::Vector3f(0, 0, 1)).norm(), 0, 1e-6);
  // Half strength: halfway between (in the blend), still a unit vector, tilted less.
  br::NormalImage half = plate(40, Eigen::Vector3f(0.5f, 0.3f, 1));
  br::apply_stroke(half, dab(br::Brush::Flatten, 20.5, 20.5, 6, 0.5));
  const Eigen::Vector3f n = half.normals[half.index(20, 20)];
  EXPECT_NEAR(n.norm(), 1, 1e-6);
  EXPECT_GT(n.z(), plate(40, Eigen::Vector3f(0.5f, 0.3f, 1)).normals[half.index(20, 20)].z());
  EXPECT_LT(n.z(), 1 - 1e-3);
}

TEST(Edit, SmoothKeepsAConstantFieldAndDampsAChequerboard) {
  br::NormalImage constant = plate(40, Eigen::Vector3f(0.1f, 0.2f, 1));
  const br::NormalImage before = constant;
  br::apply_stroke(constant, dab(br::Brush::Smooth, 20, 20, 10, 1));
  for (std::size_t i = 0; i < constant.pixel_count(); ++i)
    EXPECT_NEAR((constant.normals[i] - before.normals[i]).norm(), 0, 1e-6);
  br::NormalImage chequer = plate(40);
  for (int r = 2; r < 38; ++r)
    for (int c = 2; c < 38; ++c)
      chequer.normals[chequer.index(c, r)] =
          Eigen::Vector3f((c + r) % 2 ? 0.4f : -0.4f, 0, 1).normalized();
  br::apply_stroke(chequer, dab(br::Brush::Smooth, 20, 20, 12, 1));
  // At the centre the weight is 1: the mean of a 7 x 7 window of alternating tilts, nearly flat.
  EXPECT_LT(std::abs(chequer.normals[chequer.index(20, 20)].x()), 0.05);
}

TEST(Edit, EraseThenRestoreGivesTheOriginalBack) {
  const br::NormalImage original = plate(50, Eigen::Vector3f(0.3f, 0.1f, 1));
  br::NormalImage image = original;
  br::Stroke s = dab(br::Brush::Erase, 25, 25, 8);
  br::apply_stroke(image, s);
  EXPECT_EQ(image.foreground[image.index(25, 25)], 0);
  EXPECT_EQ(image.normals[image.index(25, 25)], Eigen::Vector3f(0, 0, 1));
  EXPECT_EQ(image.foreground[image.index(40, 40)], 1);
  s.brush = br::Brush::Restore;
  br::apply_stroke(image, s, &original);
  EXPECT_EQ(image.foreground, original.foreground);
  EXPECT_EQ(image.normals, original.normals);
}

TEST(Edit, StrokesOffTheImageChangeNothing) {
  br::NormalImage image = plate(20);
  const br::NormalImage original = image;
  const br::PixelBox box = br::apply_stroke(image, dab(br::Brush::Erase, -50, -50, 5));
  EXPECT_TRUE(box.empty());
  EXPECT_EQ(image.foreground, original.foreground);
}

TEST(Edit, RefusesBadStrokes) {
  br::NormalImage image = plate(20);
  const auto parameter_of = [&](br::Stroke s, const br::NormalImage* original = nullptr) {
    try {
      br::apply_stroke(image, s, original);
    } catch (const br::InvalidInputError& e) {
      return e.parameter();
    }
    return std::string("accepted");
  };
  br::Stroke none = dab(br::Brush::Raise, 5, 5, 3);
  none.points.clear();
  EXPECT_EQ(parameter_of(none), "points");
  EXPECT_EQ(parameter_of(dab(br::Brush::Raise, NAN, 5, 3)), "points");
  EXPECT_EQ(parameter_of(dab(br::Brush::Raise, 5, 5, 0)), "radius");
  EXPECT_EQ(parameter_of(dab(br::Brush::Raise, 5, 5, INFINITY)), "radius");
  EXPECT_EQ(parameter_of(dab(br::Brush::Raise, 5, 5, 3, 1.5)), "strength");
  EXPECT_EQ(parameter_of(dab(br::Brush::Raise, 5, 5, 3, NAN)), "strength");
  EXPECT_EQ(parameter_of(dab(br::Brush::Restore, 5, 5, 3)), "original");
  const br::NormalImage other = plate(10);
  EXPECT_EQ(parameter_of(dab(br::Brush::Restore, 5, 5, 3), &other), "original");
  EXPECT_EQ(br::parse_brush("smooth"), br::Brush::Smooth);
  for (br::Brush b : {br::Brush::Flatten, br::Brush::Smooth, br::Brush::Raise, br::Brush::Lower,
                      br::Brush::Erase, br::Brush::Restore})
    EXPECT_EQ(br::parse_brush(br::brush_name(b)), b);
  EXPECT_THROW(br::parse_brush("Raise"), br::InvalidInputError);
}

// What the studio shows: a raise stroke lifts the solved relief under it and leaves it, far
// away, where it was (to 1e-6 of its height range). With a weak pull toward delta the relief
// rises by the bump itself (the edited slopes are its gradient); the paper's beta = 0.1 keeps
// the share k^2 / (k^2 + beta) of a bump of wavenumber k: less, the wider the bump.
struct Rise {
  double centre = 0, far = 0, range = 0;
};
Rise raise_relief(double beta, double radius, double strength) {
  br::NormalImage image = plate(128, Eigen::Vector3f(0.05f, 0.02f, 1));
  br::ReliefOptions options;
  options.mesh = br::MeshMode::Full;
  options.params.solver = br::SolverKind::Direct;
  options.params.beta = beta;
  br::ReliefSession session(image, options);
  const Eigen::VectorXd before = session.level().heights;
  br::apply_stroke(image, dab(br::Brush::Raise, 64, 64, radius, strength));
  session.set_normals(image.normals);
  EXPECT_FALSE(session.last_update().refactored);
  const Eigen::VectorXd after = session.level().heights;
  const br::PlanarMesh& mesh = session.level().planar;
  Rise rise;
  rise.range = before.maxCoeff() - before.minCoeff();
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v) {
    const double x = mesh.vertices(v, 0), y = 128 - mesh.vertices(v, 1);  // y down
    const double d = std::hypot(x - 64, y - 64);
    if (d < 1) rise.centre = std::max(rise.centre, after(v) - before(v));
    if (d > radius + 40) rise.far = std::max(rise.far, std::abs(after(v) - before(v)));
  }
  return rise;
}

TEST(Edit, ARaiseStrokeLiftsTheReliefOnlyUnderIt) {
  const double radius = 12, strength = 0.5, bump = strength * radius;
  const Rise loose = raise_relief(1e-4, radius, strength);
  EXPECT_NEAR(loose.centre, bump, 0.1 * bump);
  const Rise paper = raise_relief(0.1, radius, strength);
  EXPECT_GT(paper.centre, 0.1 * bump);
  EXPECT_LT(paper.centre, 0.5 * bump);
  EXPECT_LT(paper.far, 1e-6 * paper.range);
}

}  // namespace

namespace {

// The session recomputes only the facet targets a stroke touches (update_facet_target_slopes):
// the heights must be those of a full recomputation, which set_options with unchanged options
// forces, to the bit.
TEST(Edit, ASessionsIncrementalTargetsEqualAFullRecomputation) {
  br::NormalImage image = br::render_analytic_normals(br::medallion_scene(), 160, 160);
  br::ReliefOptions options;  // adaptive, pixel targets
  br::ReliefSession session(image, options);
  br::Stroke s = dab(br::Brush::Raise, 60, 70, 14, 0.5);
  s.points.emplace_back(100, 90);
  br::apply_stroke(image, s);
  session.set_normals(image.normals);
  br::apply_stroke(image, dab(br::Brush::Smooth, 120, 40, 9, 0.8));
  session.set_normals(image.normals);
  EXPECT_FALSE(session.last_update().remeshed);
  const Eigen::VectorXd incremental = session.level().heights;
  session.set_options(session.options());
  EXPECT_FALSE(session.last_update().remeshed);
  ASSERT_EQ(session.level().heights.size(), incremental.size());
  EXPECT_EQ((session.level().heights - incremental).cwiseAbs().maxCoeff(), 0.0);
}

}  // namespace
