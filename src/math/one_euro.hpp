// The One Euro filter (Casiez, Roussel, Vogel, CHI 2012): an adaptive low-pass whose cutoff
// rises with the signal's speed, so a still face stops jittering while a fast mouth still
// follows. One filter per scalar; landmark sets use one per coordinate.
#pragma once

namespace persona {

struct OneEuroParams {
  double min_cutoff = 1.0;  ///< Hz: the cutoff at rest (lower = smoother when still)
  double beta = 0.05;       ///< cutoff increase per unit of speed (higher = less lag)
  double d_cutoff = 1.0;    ///< Hz: cutoff of the speed estimate
};

class OneEuroFilter {
 public:
  /// Filters x sampled dt seconds after the previous sample (dt > 0).
  double operator()(double x, double dt, const OneEuroParams& p);
  void reset() { initialised_ = false; }

 private:
  bool initialised_ = false;
  double x_ = 0, dx_ = 0;
};

}  // namespace persona
