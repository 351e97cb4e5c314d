#include "math/one_euro.hpp"

#include <cmath>

namespace persona {
namespace {

// Smoothing factor of a first-order low-pass at `cutoff` Hz for a step of dt seconds.
double alpha(double cutoff, double dt) {
  const double tau = 1.0 / (2 * M_PI * cutoff);
  return 1.0 / (1.0 + tau / dt);
}

}  // namespace

double OneEuroFilter::operator()(double x, double dt, const OneEuroParams& p) {
  if (!initialised_ || !(dt > 0)) {
    initialised_ = true;
    x_ = x, dx_ = 0;
    return x;
  }
  const double a_d = alpha(p.d_cutoff, dt);
  dx_ += a_d * ((x - x_) / dt - dx_);
  const double a = alpha(p.min_cutoff + p.beta * std::abs(dx_), dt);
  x_ += a * (x - x_);
  return x_;
}

}  // namespace persona
