#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "crush/fracture/fracture.h"

namespace crush::fracture {
namespace {

TEST(Weibull, StrengthScalesAsDiameterToMinusThreeOverM) {
  for (const double m : {1.5, 3.0, 6.0}) {
    const double d = 1.7;
    const double ratio =
        weibull_strength(10.0, 2.0 * d, 2.0, m, 0.6) / weibull_strength(10.0, d, 2.0, m, 0.6);
    EXPECT_NEAR(ratio, std::pow(2.0, -3.0 / m), 1e-12);
  }
}

TEST(Weibull, AtTheReferenceDiameterPfPointSixGivesTheTableValue) {
  const double s0 = 20.0;
  EXPECT_NEAR(weibull_strength(s0, 2.0, 2.0, 3.0, 0.6), s0 * std::pow(-std::log(0.4), 1.0 / 3.0),
              1e-12);
}

TEST(Weibull, ShearStrengthDefaultsToTheTensileOne) {
  FractureSettings settings;
  const Strengths s = strengths(settings, 2.0, 0.6);
  EXPECT_EQ(s.shear, s.tensile);
  settings.shear_strength = 12345.0;
  EXPECT_NEAR(strengths(settings, 2.0, 0.6).shear / s.tensile, 12345.0 / 16327.0, 1e-12);
}

// Strengths sigma_C = 20, sigma_T = 10 (shear = 10): slope sigma_T / sigma_C = 0.5.
constexpr Strengths kStrengths{20.0, 10.0, 10.0};

FailureMode mode(double s1, double s2, double s3) {
  return failure_mode(Vec3(s1, s2, s3), kStrengths);
}

TEST(Criterion, CompressionCutOff) {
  // All compressive, s3 beyond -20, but not on the shear side: |s1 - 0.5 s3| <= 10.
  EXPECT_EQ(mode(-1.0, -5.0, -21.0), FailureMode::kCompression);  // |-1 + 10.5| = 9.5
  EXPECT_EQ(mode(-1.0, -5.0, -19.0), FailureMode::kNone);         // |-1 + 9.5| = 8.5
}

TEST(Criterion, TensionCutOff) {
  EXPECT_EQ(mode(10.5, 8.0, 1.0), FailureMode::kTension);  // s3 > 0, s1 > 10
  EXPECT_EQ(mode(9.5, 8.0, 1.0), FailureMode::kNone);      // |9.5 - 0.5| = 9 <= 10
}

TEST(Criterion, ShearLine) {
  // Uniaxial compression: |0 - 0.5 s3| > 10 exactly when s3 < -20 = -sigma_C.
  EXPECT_EQ(mode(0.0, 0.0, -20.5), FailureMode::kShear);
  EXPECT_EQ(mode(0.0, 0.0, -19.5), FailureMode::kNone);
  // Mixed signs: s1 = 6, s3 = -9: |6 + 4.5| = 10.5 > 10; s3 = -7: |6 + 3.5| = 9.5.
  EXPECT_EQ(mode(6.0, 0.0, -9.0), FailureMode::kShear);
  EXPECT_EQ(mode(6.0, 0.0, -7.0), FailureMode::kNone);
}

TEST(Criterion, Corners) {
  // Tension corner (s1 = sigma_T, s3 = 0): on the envelope, not beyond it.
  EXPECT_EQ(mode(10.0, 0.0, 0.0), FailureMode::kNone);
  EXPECT_EQ(mode(10.0 + 1e-9, 0.0, 1e-12), FailureMode::kTension);
  // Compression corner (s1 = 0, s3 = -sigma_C): on the shear line, not beyond.
  EXPECT_EQ(mode(0.0, 0.0, -20.0), FailureMode::kNone);
  EXPECT_EQ(mode(-1e-12, 0.0, -20.0 - 1e-9), FailureMode::kCompression);
  // Unstressed grain.
  EXPECT_EQ(mode(0.0, 0.0, 0.0), FailureMode::kNone);
}

// The ratio is the factor by which the strengths would have to shrink for the grain to break:
// scaled by just less than it the criterion fires, by just more it does not, on every branch.
TEST(FailureRatio, IsWhereTheCriterionFiresWhenTheStrengthsScale) {
  const std::vector<Vec3> states = {
      {-1.0, -5.0, -21.0},  // compression
      {10.5, 8.0, 1.0},     // tension
      {0.0, 0.0, -20.5},    // shear, uniaxial
      {6.0, 0.0, -7.0},     // shear, mixed signs, below the envelope
      {-0.3, -0.4, -2.0},   // far below it
      {2.0, 1.5, 0.2},      // tension side, below
  };
  for (const Vec3& s : states) {
    const double r = failure_ratio(s, kStrengths);
    ASSERT_GT(r, 0.0);
    const auto scaled = [&](double factor) {
      return Strengths{kStrengths.compressive * factor, kStrengths.tensile * factor,
                       kStrengths.shear * factor};
    };
    EXPECT_NE(failure_mode(s, scaled(r * (1.0 - 1e-9))), FailureMode::kNone) << s.transpose();
    EXPECT_EQ(failure_mode(s, scaled(r * (1.0 + 1e-9))), FailureMode::kNone) << s.transpose();
  }
  EXPECT_NEAR(failure_ratio(Vec3(0.0, 0.0, -10.0), kStrengths), 0.5, 1e-15);  // shear: 5 / 10
  EXPECT_NEAR(failure_ratio(Vec3(-1.0, -1.0, -19.0), kStrengths), 0.95, 1e-15);  // -s3 / 20
  EXPECT_EQ(failure_ratio(Vec3::Zero(), kStrengths), 0.0);
}

TEST(PrincipalStresses, AreSortedDescendingWithOrthonormalAxes) {
  Mat3 stress;
  stress << -3.0, 1.0, 0.0, 1.0, 2.0, 0.5, 0.0, 0.5, -10.0;
  const PrincipalStresses p = principal_stresses(stress);
  EXPECT_GE(p.values[0], p.values[1]);
  EXPECT_GE(p.values[1], p.values[2]);
  for (int k = 0; k < 3; ++k) {
    EXPECT_LT((stress * p.axes.col(k) - p.values[k] * p.axes.col(k)).norm(), 1e-12);
  }
  EXPECT_LT((p.axes.transpose() * p.axes - Mat3::Identity()).norm(), 1e-12);
}

TEST(SplitPlane, NearSphericalGrainSplitsAlongTheStressDirection) {
  const Vec3 n1 = Vec3::UnitX();
  const Vec3 n3 = Vec3::UnitZ();
  const Vec3 n_sigma = (n1 + n3).normalized();
  const Vec3 normal = split_normal(n1, n3, Vec3::UnitY(), 0.999, 1.0);
  EXPECT_GT(normal.dot(n_sigma), 0.999);
  EXPECT_NEAR(split_normal(n1, n3, Vec3::UnitY(), 1.0, 1.0).dot(n_sigma), 1.0, 1e-14);
}

TEST(SplitPlane, ElongatedGrainBlendsAsTheFormulaGives) {
  // Grain elongated 3:1 along x: n_I = x, lambda = 1/3, beta = 1.
  const Vec3 n1 = Vec3(0.0, 1.0, 0.0);
  const Vec3 n3 = Vec3(0.0, 0.0, 1.0);
  const Vec3 expected = ((1.0 / 3.0) * 0.5 * (n1 + n3) + (2.0 / 3.0) * Vec3::UnitX()).normalized();
  EXPECT_LT((split_normal(n1, n3, Vec3::UnitX(), 1.0 / 3.0, 1.0) - expected).norm(), 1e-14);
  // beta = 0 always takes n_sigma; a large beta tends to n_I.
  EXPECT_LT((split_normal(n1, n3, Vec3::UnitX(), 1.0 / 3.0, 0.0) - (n1 + n3).normalized()).norm(),
            1e-14);
  EXPECT_GT(split_normal(n1, n3, Vec3::UnitX(), 1.0 / 3.0, 40.0).x(), 0.999999);
}

TEST(SplitPlane, OppositeSignsOfStressAndInertiaAxesDoNotCancel) {
  const Vec3 n1 = Vec3::UnitX();
  const Vec3 n3 = Vec3::UnitZ();
  const Vec3 diagonal = (n1 + n3).normalized();
  // n_I anti-parallel to n_sigma = (n1 + n3) / 2, |n_sigma| = 1/sqrt(2): at
  // lambda = 1 / (1 + 1/sqrt(2)) a blend without sign alignment would be the zero vector.
  const double lambda = 1.0 / (1.0 + 1.0 / std::sqrt(2.0));
  const Vec3 normal = split_normal(n1, n3, -diagonal, lambda, 1.0);
  EXPECT_NEAR(normal.norm(), 1.0, 1e-14);
  EXPECT_NEAR(std::abs(normal.dot(diagonal)), 1.0, 1e-14);
}

TEST(FractureSettings, InvalidValuesNameTheField) {
  FractureSettings s;
  s.failure_probability = 1.0;
  EXPECT_NE(validate(s).error().message.find("failure_probability"), std::string::npos);
  s = FractureSettings{};
  s.weibull_modulus = 0.0;
  EXPECT_NE(validate(s).error().message.find("weibull_modulus"), std::string::npos);
  s = FractureSettings{};
  s.compressive_strength = -1.0;
  EXPECT_NE(validate(s).error().message.find("compressive_strength"), std::string::npos);
  EXPECT_TRUE(validate(FractureSettings{}).ok());
}

}  // namespace
}  // namespace crush::fracture
