// Feature lines, distances and the density of Eq. 1.
#include <gtest/gtest.h>

#include "basrelief/features.h"
#include "basrelief/render.h"

namespace br = basrelief;

TEST(Features, CannyFindsPyramidCreasesAndTheOutline) {
  const int size = 128;
  const br::NormalImage image = br::render_analytic_normals(br::pyramid(0.35, 0.5), size, size);
  const br::FeatureMap f = br::detect_features(image);
  EXPECT_GT(f.canny_high, 0);
  EXPECT_LE(f.canny_low, f.canny_high);
  // Every object pixel next to the background is a feature.
  for (int r = 1; r + 1 < size; ++r)
    for (int c = 1; c + 1 < size; ++c) {
      const std::size_t i = image.index(c, r);
      if (image.foreground[i] && (!image.foreground[i - 1] || !image.foreground[i + 1] ||
                                  !image.foreground[i - size] || !image.foreground[i + size])) {
        ASSERT_EQ(f.feature[i], 1) << c << ", " << r;
      }
    }
  // The diagonal creases are found: most pixels near the diagonals (away from the apex and the
  // base) are within a pixel of a feature; the flat faces between them are not features.
  int near_crease = 0, on_crease = 0, mid_face_features = 0;
  for (int k = 30; k < 58; ++k) {
    const int c = k, r = k;  // the main diagonal, from the upper left toward the centre
    ++on_crease;
    bool found = false;
    for (int d = -1; d <= 1; ++d) found |= f.feature[image.index(c + d, r)] != 0;
    near_crease += found;
    mid_face_features += f.feature[image.index(64, k)];  // the middle of the top face's column
  }
  EXPECT_GT(near_crease, 0.8 * on_crease);
  EXPECT_EQ(mid_face_features, 0);
}

TEST(Features, ThresholdsCanBeSetAndAFlatImageHasOnlyItsOutline) {
  br::NormalImage image = br::render_analytic_normals(br::pyramid(0.35, 0.5), 64, 64);
  br::FeatureOptions options;
  options.canny_low = 1e6;
  options.canny_high = 2e6;
  const br::FeatureMap f = br::detect_features(image, options);
  EXPECT_EQ(f.canny_high, 2e6);
  options.include_mask_boundary = false;
  EXPECT_EQ(br::detect_features(image, options).count, 0u);
  EXPECT_GT(f.count, 0u);  // the outline only
}

TEST(Features, DistanceTransformIsEuclidean) {
  br::FeatureMap f;
  f.width = 40;
  f.height = 30;
  f.feature.assign(40 * 30, 0);
  f.feature[10 * 40 + 5] = 1;  // (col 5, row 10)
  f.count = 1;
  const std::vector<float> d = br::feature_distance(f);
  for (int r = 0; r < 30; ++r)
    for (int c = 0; c < 40; ++c)
      ASSERT_NEAR(d[static_cast<std::size_t>(r) * 40 + c], std::hypot(c - 5, r - 10),
                  1e-3 * (1 + std::hypot(c - 5, r - 10)));
}

TEST(Features, DensityFollowsEquationOne) {
  const std::vector<float> d = {0.0f, 0.5f, 1.0f, 2.0f, 10.0f};
  const std::vector<float> rho = br::density_from_distance(d, 5.0 / 9.0, 1.0);
  EXPECT_FLOAT_EQ(rho[0], 1.0f);
  EXPECT_FLOAT_EQ(rho[1], 1.0f);
  EXPECT_FLOAT_EQ(rho[2], 1.0f);
  EXPECT_NEAR(rho[3], std::pow(2.0, -5.0 / 9.0), 1e-6);
  EXPECT_NEAR(rho[4], std::pow(10.0, -5.0 / 9.0), 1e-6);
  const std::vector<float> finer = br::density_from_distance(d, 0.5, 0.2);
  EXPECT_NEAR(finer[4], std::pow(50.0, -0.5), 1e-6);
  EXPECT_THROW(br::density_from_distance(d, -1), br::InvalidInputError);
}

TEST(Features, FractionsParse) {
  EXPECT_DOUBLE_EQ(br::parse_fraction("5/9"), 5.0 / 9.0);
  EXPECT_DOUBLE_EQ(br::parse_fraction("0.5"), 0.5);
  EXPECT_DOUBLE_EQ(br::parse_fraction("2"), 2.0);
  for (const char* bad : {"", "a", "5/", "/9", "5/0", "1/2/3", "0.5x"})
    EXPECT_THROW(br::parse_fraction(bad), br::InvalidInputError) << bad;
}
