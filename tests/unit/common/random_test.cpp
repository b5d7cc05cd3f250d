#include "crush/common/random.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace crush {
namespace {

TEST(Rng, UniformIsInTheUnitIntervalWithTheRightMoments) {
  Rng rng(123);
  const int n = 100000;
  double sum = 0.0;
  double sum_squares = 0.0;
  for (int i = 0; i < n; ++i) {
    const double x = rng.uniform();
    ASSERT_GE(x, 0.0);
    ASSERT_LT(x, 1.0);
    sum += x;
    sum_squares += x * x;
  }
  EXPECT_NEAR(sum / n, 0.5, 5.0 * std::sqrt(1.0 / 12.0 / n));
  EXPECT_NEAR(sum_squares / n, 1.0 / 3.0, 0.005);
}

TEST(Rng, BelowCoversItsRangeEvenly) {
  Rng rng(5);
  std::vector<int> counts(7, 0);
  const int n = 70000;
  for (int i = 0; i < n; ++i)
    ++counts[rng.below(7)];
  for (int count : counts)
    EXPECT_NEAR(count, n / 7, 5.0 * std::sqrt(n / 7.0));
}

TEST(Rng, SeedsGiveReproducibleDistinctStreams) {
  Rng a(1), b(1), c(2);
  for (int i = 0; i < 100; ++i) {
    const auto x = a.next_u64();
    EXPECT_EQ(x, b.next_u64());
    EXPECT_NE(x, c.next_u64());
  }
}

}  // namespace
}  // namespace crush
