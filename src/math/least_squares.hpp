// The least-squares slope of one series on another: how far y moves per unit of x.
#pragma once

#include <cassert>
#include <cmath>
#include <limits>
#include <vector>

namespace persona {

/// The slope b of y ~ a + b x over the pairs; NaN for fewer than two pairs or when the
/// standard deviation of x is below `min_x_sd` (a still x says nothing of y's response).
inline double least_squares_slope(const std::vector<double>& x, const std::vector<double>& y,
                                  double min_x_sd = 0) {
  assert(x.size() == y.size());
  const double n = static_cast<double>(x.size());
  if (x.size() < 2) return std::numeric_limits<double>::quiet_NaN();
  double mx = 0, my = 0;
  for (size_t i = 0; i < x.size(); ++i) mx += x[i], my += y[i];
  mx /= n, my /= n;
  double sxx = 0, sxy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    sxx += (x[i] - mx) * (x[i] - mx);
    sxy += (x[i] - mx) * (y[i] - my);
  }
  if (!(sxx > 0) || std::sqrt(sxx / n) < min_x_sd) return std::numeric_limits<double>::quiet_NaN();
  return sxy / sxx;
}

}  // namespace persona
