// The depth-based methods (methods.h) against the analytic cases of ../shared/paper/baselines.md
// sections 1 and 2, the heightmap filters, and depth images through make_relief.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <functional>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "basrelief/geometry.h"
#include "basrelief/io.h"
#include "basrelief/methods.h"
#include "basrelief/pipeline.h"
#include "test_helpers.h"

namespace br = basrelief;
using br::testing::TempDir;

namespace {

// A depth image of z(col, row) (pixel indices), foreground where inside(col, row).
br::DepthImage depth_of(int w, int h, const std::function<double(int, int)>& z,
                        const std::function<bool(int, int)>& inside = {}) {
  br::DepthImage d;
  d.width = w;
  d.height = h;
  d.heights.assign(d.pixel_count(), 0.0f);
  d.foreground.assign(d.pixel_count(), 1);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const std::size_t i = d.index(c, r);
      d.foreground[i] = !inside || inside(c, r) ? 1 : 0;
      if (d.foreground[i]) d.heights[i] = static_cast<float>(z(c, r));
    }
  return d;
}

br::Weyrich2007Options plain_weyrich(double alpha) {
  br::Weyrich2007Options o;
  o.alpha = alpha;
  o.tau = 1e9;  // no silhouettes
  o.unsharp_gain = 0;
  o.solver = br::SolverKind::Direct;
  return o;
}

double compression(double alpha, double x) { return std::log1p(alpha * x) / alpha; }

}  // namespace

// Digest section 1, analytic test 1: a ramp of slope s comes out a ramp of slope C(s).
TEST(Weyrich2007, CompressesARampByTheAttenuation) {
  const int w = 40, h = 24;
  for (const auto& [s, alpha] : {std::pair{1.0, 10.0}, {0.3, 2.0}, {2.0, 0.5}}) {
    // Along x (columns): heights grow to the right.
    const Eigen::VectorXd rx =
        br::weyrich2007(depth_of(w, h, [&](int c, int) { return s * c; }), plain_weyrich(alpha));
    // Along the rows, downward in the image: the relief falls toward the bottom the same way.
    const Eigen::VectorXd ru =
        br::weyrich2007(depth_of(w, h, [&](int, int r) { return s * r; }), plain_weyrich(alpha));
    // Diagonal: the magnitude s * sqrt(2) is compressed, the direction kept.
    const Eigen::VectorXd rd = br::weyrich2007(
        depth_of(w, h, [&](int c, int r) { return s * (c + r); }), plain_weyrich(alpha));
    const double expected = compression(alpha, s);
    const double diagonal = compression(alpha, s * std::sqrt(2.0)) / std::sqrt(2.0);
    if (s == 1.0 && alpha == 10.0) {
      EXPECT_NEAR(expected, 0.2397895, 1e-7);
    }
    double worst = 0;
    for (int r = 0; r < h; ++r)
      for (int c = 0; c + 1 < w; ++c) {
        const int i = r * w + c;
        worst = std::max(worst, std::abs(rx[i + 1] - rx[i] - expected));
        worst = std::max(worst, std::abs(rd[i + 1] - rd[i] - diagonal));
      }
    for (int r = 0; r + 1 < h; ++r)
      for (int c = 0; c < w; ++c) {
        const int i = r * w + c;
        worst = std::max(worst, std::abs(ru[i + w] - ru[i] - expected));
        worst = std::max(worst, std::abs(rd[i + w] - rd[i] - diagonal));
      }
    EXPECT_LT(worst, 1e-6) << "s " << s << ", alpha " << alpha;
    EXPECT_NEAR(rx.minCoeff(), 0.0, 1e-9);  // no background: the lowest point at 0
  }
}

// Digest section 1, analytic test 2: a disk of height 1 with a small sinusoid on it: the step
// vanishes and the detail keeps about 0.971 of its amplitude (the digest's simulation, 128^2,
// forward differences, the section 0 solver, no unsharp masking).
TEST(Weyrich2007, RemovesTheStepAtASilhouetteAndKeepsTheDetail) {
  const int n = 128;
  const double cx = 64, cy = 64;
  auto radius = [&](int c, int r) { return std::hypot(c + 0.5 - cx, r + 0.5 - cy); };
  const br::DepthImage disk = depth_of(n, n, [&](int c, int r) {
    return radius(c, r) < 40 ? 1.0 + 0.01 * std::sin(2 * M_PI * c / 8.0) : 0.0;
  });
  br::Weyrich2007Options o = plain_weyrich(10);
  o.tau = 0.5;
  const Eigen::VectorXd z = br::weyrich2007(disk, o);
  double in = 0, out = 0;
  int n_in = 0, n_out = 0;
  // Fit a sin + b cos + c inside radius 30.
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atb = Eigen::Vector3d::Zero();
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const double v = z[r * n + c];
      if (radius(c, r) < 40) {
        in += v;
        ++n_in;
      } else {
        out += v;
        ++n_out;
      }
      if (radius(c, r) < 30) {
        const Eigen::Vector3d row(std::sin(2 * M_PI * c / 8.0), std::cos(2 * M_PI * c / 8.0), 1);
        ata += row * row.transpose();
        atb += row * v;
      }
    }
  const double step = in / n_in - out / n_out;
  EXPECT_LT(std::abs(step), 2e-3) << "the step of 1 should vanish (digest: 1.5e-4)";
  const Eigen::Vector3d fit = ata.ldlt().solve(atb);
  const double ratio = std::hypot(fit[0], fit[1]) / 0.01;
  EXPECT_NEAR(ratio, 0.971, 0.01);
  // Without the threshold the step stays (compressed by C, with nothing to remove it).
  o.tau = 1e9;
  const Eigen::VectorXd kept = br::weyrich2007(disk, o);
  double in_kept = 0, out_kept = 0;
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) (radius(c, r) < 40 ? in_kept : out_kept) += kept[r * n + c];
  EXPECT_GT(in_kept / n_in - out_kept / n_out, 0.1);
}

// An occlusion inside the object: a near plateau in front of a far one, the background masked.
// The silhouette threshold removes the jump; the object rests on the ground (held at 0).
TEST(Weyrich2007, RemovesAnOcclusionJumpInsideTheObject) {
  const int w = 60, h = 40;
  const br::DepthImage scene = depth_of(
      w, h, [](int c, int) { return c < 30 ? 20.0 : 100.0; },
      [](int c, int r) { return c >= 5 && c < 55 && r >= 5 && r < 35; });
  const Eigen::VectorXd z = br::weyrich2007(scene, {});
  const double left = z[20 * w + 29], right = z[20 * w + 30];
  EXPECT_LT(std::abs(right - left), 0.05) << "the 80 px jump should vanish";
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      if (!scene.foreground[scene.index(c, r)]) {
        EXPECT_EQ(z[r * w + c], 0.0);
      }
  EXPECT_LT(z.cwiseAbs().maxCoeff(), 0.05);  // both plateaux are flat: nothing is left
}

TEST(Weyrich2007, UnsharpMaskingBoostsDetailAndTheStepIsKeptWhenAsked) {
  const int n = 96;
  const br::DepthImage bumps = depth_of(n, n, [](int c, int r) {
    return 0.2 * c + 0.5 * std::sin(2 * M_PI * c / 6.0) * std::sin(2 * M_PI * r / 6.0);
  });
  br::Weyrich2007Options plain = plain_weyrich(10), sharp = plain;
  sharp.unsharp_gain = 1;
  sharp.unsharp_sigma = 4;
  auto detail = [&](const Eigen::VectorXd& z) {  // RMS of the second difference along x
    double s = 0;
    for (int r = 10; r < n - 10; ++r)
      for (int c = 10; c < n - 10; ++c) {
        const int i = r * n + c;
        s += std::pow(z[i + 1] - 2 * z[i] + z[i - 1], 2);
      }
    return std::sqrt(s);
  };
  EXPECT_GT(detail(br::weyrich2007(bumps, sharp)), 1.3 * detail(br::weyrich2007(bumps, plain)));

  // A step of 50 with tau = 5: removed, or left at silhouette_step.
  const br::DepthImage step = depth_of(40, 20, [](int c, int) { return c < 20 ? 0.0 : 50.0; });
  br::Weyrich2007Options o = plain_weyrich(10);
  o.tau = 5;
  o.silhouette_step = 0.5;
  const Eigen::VectorXd z = br::weyrich2007(step, o);
  EXPECT_NEAR(z[10 * 40 + 20] - z[10 * 40 + 19], 0.5, 1e-6);
}

// Digest section 2: with one window over the whole image, unit weights and no clipping, the
// method is global histogram equalisation, which maps h = v^2 (v uniform) to a linear ramp.
TEST(Sun2009, OneWindowUnitWeightsNoClipIsGlobalEqualisation) {
  const int w = 256, h = 16;
  const br::DepthImage squares = depth_of(w, h, [&](int c, int) {
    const double v = (c + 0.5) / w;
    return 100.0 * v * v;
  });
  br::Sun2009Options o;
  o.windows = {1.0};
  o.weight_power = 0;
  o.clip = 0;
  o.bins = 4096;
  o.height = 1;
  const Eigen::VectorXd z = br::sun2009(squares, o);
  double worst = 0, worst_identity = 0;
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const double v = (c + 0.5) / w;
      worst = std::max(worst, std::abs(z[r * w + c] - v));
      worst_identity = std::max(worst_identity, std::abs(v * v - v));
    }
  // Within a column's share of the pixels (the CDF's own step), far from the unequalised v^2.
  EXPECT_LT(worst, 1.0 / w);
  EXPECT_GT(worst_identity, 0.2);
}

// Full clipping (c = 1) holds every window's histogram flat: the linear rescale, whatever the
// windows and weights.
TEST(Sun2009, FullClippingIsTheLinearRescale) {
  const int w = 90, h = 70;
  const br::DepthImage scene = depth_of(
      w, h,
      [](int c, int r) {
        return 30 + 40 * std::exp(-((c - 40) * (c - 40) + (r - 30) * (r - 30)) / 300.0) + 0.1 * c;
      },
      [](int c, int r) { return std::hypot(c - 45, r - 35) < 32; });
  br::Sun2009Options o;
  o.clip = 1;
  o.height = 10;
  const Eigen::VectorXd z = br::sun2009(scene, o);
  double lo = INFINITY, hi = -INFINITY;
  for (std::size_t i = 0; i < scene.pixel_count(); ++i)
    if (scene.foreground[i]) {
      lo = std::min<double>(lo, scene.heights[i]);
      hi = std::max<double>(hi, scene.heights[i]);
    }
  double worst = 0;
  for (std::size_t i = 0; i < scene.pixel_count(); ++i) {
    const double expected = scene.foreground[i] ? 10 * (scene.heights[i] - lo) / (hi - lo) : 0.0;
    worst = std::max(worst, std::abs(z[static_cast<Eigen::Index>(i)] - expected));
  }
  EXPECT_LT(worst, 1e-4);
  // And without the clip it is not linear (the test would pass for any method otherwise).
  o.clip = 0;
  const Eigen::VectorXd free = br::sun2009(scene, o);
  double differ = 0;
  for (std::size_t i = 0; i < scene.pixel_count(); ++i)
    if (scene.foreground[i])
      differ = std::max(differ, std::abs(free[static_cast<Eigen::Index>(i)] -
                                         10 * (scene.heights[i] - lo) / (hi - lo)));
  EXPECT_GT(differ, 0.5);
}

TEST(Sun2009, IsMonotoneInOneWindowSqueezesEmptyRangesAndSpansTheHeight) {
  // Two plateaux far apart in depth with a gentle slope on each: equalisation removes the empty
  // range between them, so the jump becomes small against the relief's height.
  const int w = 80, h = 20;
  const br::DepthImage two =
      depth_of(w, h, [](int c, int) { return c < 40 ? 0.05 * c : 500.0 + 0.05 * c; });
  br::Sun2009Options o;
  o.windows = {1.0};
  o.clip = 0;
  o.height = 8;
  const Eigen::VectorXd z = br::sun2009(two, o);
  for (int c = 0; c + 1 < w; ++c) EXPECT_LE(z[c], z[c + 1] + 1e-12) << c;
  EXPECT_NEAR(z.maxCoeff(), 8.0, 0.2);
  EXPECT_LT(z[40] - z[39], 0.2 * 8.0);  // the 500 px jump takes less than a fifth of the height
}

TEST(Methods, FiltersKeepTheBackgroundAndFlatPlateaux) {
  const br::DepthImage plateau = depth_of(
      30, 30, [](int, int) { return 10.0; }, [](int c, int r) { return c > 5 && r > 5; });
  br::DepthFilter blur;
  blur.blur_sigma = 3;
  const br::DepthImage b = br::filter_depth(plateau, blur);
  for (std::size_t i = 0; i < b.pixel_count(); ++i)
    EXPECT_NEAR(b.heights[i], plateau.foreground[i] ? 10.0f : 0.0f, 1e-5f) << i;
  const br::DepthImage ramp = depth_of(20, 4, [](int c, int) { return c; });
  br::DepthFilter gamma;
  gamma.gamma = 0.5;
  const br::DepthImage g = br::filter_depth(ramp, gamma);
  for (int c = 0; c < 20; ++c)
    EXPECT_NEAR(g.heights[static_cast<std::size_t>(c)], 19.0 * std::sqrt(c / 19.0), 1e-4);
  gamma.gamma = 0;
  try {
    br::filter_depth(ramp, gamma);
    ADD_FAILURE() << "gamma 0 accepted";
  } catch (const br::InvalidInputError& e) {
    EXPECT_EQ(e.parameter(), "depth_filter.gamma");
  }
}

TEST(Methods, NormalsOfAPlaneFollowTheConventions) {
  // z = 0.5 x + 0.25 y with y up: the row above is higher by 0.25.
  const int w = 12, h = 10;
  const br::DepthImage plane = depth_of(
      w, h, [&](int c, int r) { return 0.5 * (c + 0.5) + 0.25 * (h - r - 0.5); },
      [](int c, int r) { return c > 1 && r > 1 && c < 10; });
  const br::NormalImage n = br::normals_from_depth(plane);
  const Eigen::Vector3f expected = Eigen::Vector3f(-0.5f, -0.25f, 1.0f).normalized();
  for (std::size_t i = 0; i < n.pixel_count(); ++i) {
    const Eigen::Vector3f want = plane.foreground[i] ? expected : Eigen::Vector3f::UnitZ();
    EXPECT_LT((n.normals[i] - want).norm(), 1e-6f) << i;  // one-sided at the edges too
  }
}

// The error mesh of a depth method takes its vertices' normals from the depth (without the
// whole normal image when nothing else needs it): the same as with the image, pixel for pixel.
TEST(Methods, ErrorMeshVertexNormalsAreTheDepthNormalsWithOrWithoutTheNormalImage) {
  const int n = 48;
  const br::DepthImage dome = depth_of(
      n, n,
      [](int c, int r) {
        return std::sqrt(std::max(0.0, 500.0 - (c - 24.0) * (c - 24.0) - (r - 20.0) * (r - 20.0)));
      },
      [](int c, int r) { return std::hypot(c - 24.0, r - 20.0) < 19; });
  const br::NormalImage normals = br::normals_from_depth(dome);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c)
      ASSERT_EQ(br::depth_normal_at(dome, c, r), normals.normals[normals.index(c, r)]) << c << r;
  EXPECT_THROW(br::depth_normal_at(dome, n, 0), br::InvalidInputError);
  br::ReliefOptions o;
  o.method = br::Method::Direct;
  o.mesh = br::MeshMode::Error;
  o.max_error_fraction = 0.005;
  const br::ReliefResult lean = br::make_relief(dome, o);
  o.measure_appearance = true;  // this one builds the normal image
  const br::ReliefResult full = br::make_relief(dome, o);
  const br::PlanarMesh& a = lean.levels[0].planar;
  const br::PlanarMesh& b = full.levels[0].planar;
  ASSERT_EQ(a.vertices, b.vertices);
  EXPECT_EQ(a.fixed, b.fixed);
  EXPECT_LT((a.normals - b.normals).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_GT(std::count(a.fixed.begin(), a.fixed.end(), 0), 10);
}

// hmm's job: a 16-bit heightmap straight to a mesh, values kept, units kept.
TEST(Methods, DirectReproducesASixteenBitHeightmapInTheMesh) {
  TempDir dir;
  const int w = 48, h = 36;
  cv::Mat m(h, w, CV_16UC1, cv::Scalar(0));
  for (int r = 3; r < h - 3; ++r)
    for (int c = 3; c < w - 3; ++c)
      m.at<std::uint16_t>(r, c) =
          static_cast<std::uint16_t>(2000 + 1500 * std::sin(c * 0.3) * std::cos(r * 0.2) + 50 * c);
  ASSERT_TRUE(cv::imwrite(dir.file("hm.png"), m));
  // A CAM heightmap at 0.5 mm per pixel and 0.001 mm per step: 0.002 px of height per step.
  br::DepthLoadOptions load;
  load.depth_scale = 0.001 / 0.5;
  const br::DepthImage depth = br::load_depth_image(dir.file("hm.png"), load);

  br::ReliefOptions options;
  options.method = br::Method::Direct;
  options.mesh = br::MeshMode::Full;
  const br::ReliefResult full = br::make_relief(depth, options);
  const br::ReliefLevel& level = full.levels.at(0);
  ASSERT_EQ(level.relief.vertices.rows(), w * h);
  double worst = 0;
  for (Eigen::Index v = 0; v < level.relief.vertices.rows(); ++v) {
    const int c = static_cast<int>(level.relief.vertices(v, 0));
    const int r = h - 1 - static_cast<int>(level.relief.vertices(v, 1));
    worst =
        std::max(worst, std::abs(level.relief.vertices(v, 2) - 0.002 * m.at<std::uint16_t>(r, c)));
  }
  EXPECT_LT(worst, 1e-6);  // float heights of at most 10 px: far below a step (0.002)

  // With the physical width the mesh is in mm: a step is 0.001 mm, whatever the mesh mode.
  options.scale.width_mm = (w - 1) * 0.5;
  options.mesh = br::MeshMode::Error;
  options.max_error = 0.0005;  // mm: half a step
  const br::ReliefResult error = br::make_relief(depth, options);
  const br::ReliefLevel& e = error.levels.at(0);
  double top = 0;
  for (auto it = m.begin<std::uint16_t>(); it != m.end<std::uint16_t>(); ++it)
    top = std::max(top, 0.001 * *it);
  EXPECT_NEAR(e.z_max, top, 1e-6);
  EXPECT_NEAR(e.xy_scale, 0.5, 1e-12);
  EXPECT_LE(e.error_mesh.max_error_px * e.z_scale, 0.0005 + 1e-9);
  // Checked independently: the mesh (in pixel units) sampled at every pixel centre.
  const std::vector<double> sampled =
      br::sample_heights_at_pixels(br::lift(e.planar, e.heights), w, h);
  double worst_mm = 0;
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      worst_mm = std::max(worst_mm, std::abs(sampled[static_cast<std::size_t>(r) * w + c] * 0.5 -
                                             0.001 * m.at<std::uint16_t>(r, c)));
  EXPECT_LE(worst_mm, 0.0005 + 1e-6);  // float heights: 6e-8 relative
  EXPECT_LT(e.stats.facets, level.stats.facets);
}

TEST(Methods, DepthReliefsGoThroughEveryOutputPath) {
  const int n = 64;
  const br::DepthImage dome = depth_of(
      n, n,
      [](int c, int r) {
        return std::sqrt(std::max(0.0, 900.0 - (c - 32.0) * (c - 32.0) - (r - 32.0) * (r - 32.0)));
      },
      [](int c, int r) { return std::hypot(c - 32.0, r - 32.0) < 28; });
  for (br::Method method :
       {br::Method::Direct, br::Method::Weyrich2007, br::Method::Sun2009, br::Method::Paper}) {
    br::ReliefOptions o;
    o.method = method;
    o.mesh = method == br::Method::Paper    ? br::MeshMode::Adaptive
             : method == br::Method::Direct ? br::MeshMode::Full
                                            : br::MeshMode::Error;
    if (o.mesh == br::MeshMode::Error) o.max_error_fraction = 0.01;
    o.solid = true;
    o.scale.width_mm = 50;
    o.scale.height = 3;
    o.measure_appearance = true;
    const br::ReliefResult result = br::make_relief(dome, o);
    ASSERT_EQ(result.levels.size(), 1u) << br::method_name(method);
    const br::ReliefLevel& level = result.levels[0];
    EXPECT_NEAR(level.z_max, 3.0, 1e-9) << br::method_name(method);
    EXPECT_TRUE(br::count_edge_uses(level.relief.triangles).closed_manifold())
        << br::method_name(method);
    ASSERT_TRUE(level.appearance.has_value());
    // The direct relief on the grid has the depth's own normals (central against one-sided
    // differences aside).
    if (method == br::Method::Direct) {
      EXPECT_LT(level.appearance->median, 0.5);
    }
    EXPECT_EQ(result.method, method == br::Method::Paper ? br::Method::Paper : method);
  }
}

TEST(Methods, OptionsThatCannotWorkNameTheirParameter) {
  const br::DepthImage d = depth_of(16, 16, [](int c, int) { return c; });
  const std::vector<std::pair<std::string, std::function<void(br::ReliefOptions&)>>> cases = {
      {"mesh", [](auto& o) { o.method = br::Method::Direct; }},  // adaptive by default
      {"mesh", [](auto& o) { o.method = br::Method::Sun2009; }},
      {"mesh", [](auto& o) { o.method = br::Method::Weyrich2007; }},
      {"weyrich.alpha",
       [](auto& o) {
         o.method = br::Method::Weyrich2007;
         o.mesh = br::MeshMode::Full;
         o.weyrich.alpha = 0;
       }},
      {"weyrich.tau",
       [](auto& o) {
         o.method = br::Method::Weyrich2007;
         o.mesh = br::MeshMode::Full;
         o.weyrich.tau = std::nan("");
       }},
      {"sun.clip",
       [](auto& o) {
         o.method = br::Method::Sun2009;
         o.mesh = br::MeshMode::Full;
         o.sun.clip = 0.5;
       }},
      {"sun.windows",
       [](auto& o) {
         o.method = br::Method::Sun2009;
         o.mesh = br::MeshMode::Full;
         o.sun.windows = {0.25, -1};
       }},
      {"sun.bins",
       [](auto& o) {
         o.method = br::Method::Sun2009;
         o.mesh = br::MeshMode::Full;
         o.sun.bins = 1;
       }},
      {"depth_filter.blur_sigma",
       [](auto& o) {
         o.method = br::Method::Direct;
         o.mesh = br::MeshMode::Full;
         o.depth_filter.blur_sigma = -1;
       }},
  };
  for (const auto& [parameter, spoil] : cases) {
    br::ReliefOptions options;
    spoil(options);
    try {
      br::make_relief(d, options);
      ADD_FAILURE() << parameter << ": no error";
    } catch (const br::InvalidInputError& e) {
      EXPECT_EQ(e.parameter(), parameter) << e.what();
      EXPECT_EQ(std::string(e.what()).find("--"), std::string::npos) << e.what();
    }
  }
  // A normal image with a depth method.
  br::ReliefOptions direct;
  direct.method = br::Method::Direct;
  direct.mesh = br::MeshMode::Full;
  try {
    br::make_relief(br::normals_from_depth(d), direct);
    ADD_FAILURE() << "a normal image was taken by the direct method";
  } catch (const br::InvalidInputError& e) {
    EXPECT_EQ(e.parameter(), "method");
  }
  br::DepthImage empty = d;
  std::fill(empty.foreground.begin(), empty.foreground.end(), 0);
  EXPECT_THROW(br::make_relief(empty, direct), br::InvalidInputError);
  br::DepthImage wrong = d;
  wrong.heights.pop_back();
  EXPECT_THROW(br::make_relief(wrong, direct), br::InvalidInputError);
  br::DepthImage nan = d;
  nan.heights[5] = std::nanf("");
  EXPECT_THROW(br::make_relief(nan, direct), br::InvalidInputError);
}
