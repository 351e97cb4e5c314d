#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "math/one_euro.hpp"

using namespace persona;

TEST_CASE("one euro: still noise is damped, a fast move is followed", "[one_euro]") {
  const OneEuroParams p{1.0, 0.05, 1.0};
  const double dt = 1.0 / 30;
  std::mt19937 rng(2);
  std::normal_distribution<double> noise(0, 0.5);

  // At rest: jitter (frame-to-frame motion) drops several times.
  OneEuroFilter f;
  double raw_jitter = 0, smooth_jitter = 0, prev_raw = 10, prev_smooth = f(10, dt, p);
  for (int i = 0; i < 300; ++i) {
    const double x = 10 + noise(rng);
    const double y = f(x, dt, p);
    if (i > 30) raw_jitter += std::abs(x - prev_raw), smooth_jitter += std::abs(y - prev_smooth);
    prev_raw = x, prev_smooth = y;
  }
  CHECK(smooth_jitter < raw_jitter / 4);

  // A fast 40-unit move in 0.2 s: the filter catches up within a few frames, its lag far
  // below a fixed low-pass at the rest cutoff.
  OneEuroFilter g;
  for (int i = 0; i < 30; ++i) g(0, dt, p);
  double y = 0;
  for (int i = 1; i <= 6; ++i) y = g(40.0 * i / 6, dt, p);
  for (int i = 0; i < 3; ++i) y = g(40, dt, p);
  CHECK(y > 36);
  // The first sample passes through; a reset starts again.
  g.reset();
  CHECK(g(-5, dt, p) == -5);
}
