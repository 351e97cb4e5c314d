#include "math/tps.hpp"

#include <bit>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>

#include <Eigen/Dense>

#include "math/simd_dispatch.hpp"

namespace persona {

namespace {

// phi(d) = d^2 log d = r2 log(r2) / 2 with r2 = d^2, so no square root is needed.
inline double phi_r2(double r2) {
  return r2 > 0 ? 0.5 * r2 * std::log(r2) : 0.0;
}

// log(v) for v >= 0 (log(0) comes out finite, about -745, so r2 * log(r2) = 0 there),
// written with plain arithmetic so that the compiler vectorises the evaluation loop
// (std::log does not vectorise). Split v = m 2^e with m in [sqrt(1/2), sqrt(2)) and
// use log m = 2 atanh(f), f = (m - 1) / (m + 1), |f| < 0.1716: the series to f^19 is
// accurate to ~1e-17 relative, i.e. as exact as std::log for our purposes.
inline double log_vec(double v) {
  constexpr std::uint64_t kSqrtHalf = 0x3fe6a09e667f3bcdULL;  // bits of sqrt(0.5)
  constexpr std::uint64_t kMantissa = 0x000fffffffffffffULL;
  // Biased by 2^62 so the exponent comes out with a logical shift (no 64-bit arithmetic
  // shift in SSE2 / AVX2).
  const std::uint64_t u = std::bit_cast<std::uint64_t>(v) - kSqrtHalf + (1ULL << 62);
  const double m = std::bit_cast<double>((u & kMantissa) + kSqrtHalf);
  // Exponent to double without a cvt instruction: (u >> 52) < 2^12 goes into the mantissa of 2^52.
  const double e =
      std::bit_cast<double>((u >> 52) | 0x4330000000000000ULL) - (4503599627370496.0 + 1024.0);
  const double f = (m - 1) / (m + 1);
  const double s = f * f;
  double p = 1.0 / 19;
  p = p * s + 1.0 / 17;
  p = p * s + 1.0 / 15;
  p = p * s + 1.0 / 13;
  p = p * s + 1.0 / 11;
  p = p * s + 1.0 / 9;
  p = p * s + 1.0 / 7;
  p = p * s + 1.0 / 5;
  p = p * s + 1.0 / 3;
  p = p * s + 1.0;
  constexpr double kLn2Hi = 6.93147180369123816490e-01, kLn2Lo = 1.90821492927058770002e-10;
  return e * kLn2Hi + (e * kLn2Lo + 2 * f * p);
}

// Adds sum_k w_k phi(|(x, y) - c_k|) for x = 0 .. width-1 of one row to (ax, ay). The
// hot loop of map(), dispatched (simd_dispatch.hpp).
PERSONA_SIMD_DISPATCH void add_radial_row(const double* cx, const double* cy, const double* wx,
                                          const double* wy, int n, double y,
                                          const double* __restrict xs, int width,
                                          double* __restrict ax, double* __restrict ay) {
  for (int k = 0; k < n; ++k) {
    const double dy = y - cy[k], dy2 = dy * dy, c = cx[k], u = wx[k] * 0.5, v = wy[k] * 0.5;
    for (int x = 0; x < width; ++x) {
      const double dx = xs[x] - c;
      const double r2 = dx * dx + dy2;
      const double f = r2 * log_vec(r2);
      ax[x] += u * f;
      ay[x] += v * f;
    }
  }
}

// The basis values r2 log(r2) (twice phi) of the n points at x = 0 .. width-1 of one row,
// point by point: add_radial_row()'s values, for add_basis_row() to read (the map from a
// table; add_radial_row() fuses the two for maps made once, with no table to keep).
PERSONA_SIMD_DISPATCH void radial_row(const double* cx, const double* cy, int n, double y,
                                      const double* __restrict xs, int width,
                                      double* __restrict out) {
  for (int k = 0; k < n; ++k) {
    const double dy = y - cy[k], dy2 = dy * dy, c = cx[k];
    double* __restrict f = out + static_cast<size_t>(k) * width;
    for (int x = 0; x < width; ++x) {
      const double dx = xs[x] - c;
      const double r2 = dx * dx + dy2;
      f[x] = r2 * log_vec(r2);
    }
  }
}

// add_radial_row() from tabulated basis values: the same sums in the same order.
PERSONA_SIMD_DISPATCH void add_basis_row(const double* __restrict basis, const double* wx,
                                         const double* wy, int n, int width, double* __restrict ax,
                                         double* __restrict ay) {
  for (int k = 0; k < n; ++k) {
    const double u = wx[k] * 0.5, v = wy[k] * 0.5;
    const double* __restrict f = basis + static_cast<size_t>(k) * width;
    for (int x = 0; x < width; ++x) {
      ax[x] += u * f[x];
      ay[x] += v * f[x];
    }
  }
}

[[noreturn]] void bad(const std::string& what) {
  throw std::invalid_argument("thin-plate spline: " + what);
}

}  // namespace

struct TpsSystem::Factors {
  Eigen::MatrixXd K, Kl;   // the kernel matrix, and with lambda on its diagonal
  Eigen::MatrixXd Q1, Q2;  // P = [Q1 Q2] R
  Eigen::Matrix3d R;
  Eigen::LLT<Eigen::MatrixXd> llt;  // of Q2^T Kl Q2 (n > 3)
};

TpsSystem::TpsSystem(const std::vector<cv::Point2f>& src, double lambda) {
  const int n = static_cast<int>(src.size());
  if (n < 3) bad("needs at least 3 control points, got " + std::to_string(n));
  if (!std::isfinite(lambda) || lambda < 0)
    bad("lambda must be finite and >= 0, got " + std::to_string(lambda));
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(src[i].x) || !std::isfinite(src[i].y))
      bad("control point " + std::to_string(i) + " is not finite");

  // Collinearity: the affine part is undetermined when the centred source points span
  // less than 2 dimensions (smallest singular value ~ 0 relative to the largest).
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : src) mean += Eigen::Vector2d(p.x, p.y);
  mean /= n;
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& p : src) {
    const Eigen::Vector2d d = Eigen::Vector2d(p.x, p.y) - mean;
    cov += d * d.transpose();
  }
  const Eigen::Vector2d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(cov).eigenvalues();
  if (!(ev(1) > 0) || ev(0) <= 1e-12 * ev(1))
    bad("the " + std::to_string(n) + " source points are collinear");
  if (lambda == 0)
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j)
        if (src[i] == src[j])
          bad("source points " + std::to_string(i) + " and " + std::to_string(j) +
              " coincide, which lambda = 0 cannot interpolate");

  ctrl_.resize(n);
  for (int i = 0; i < n; ++i) ctrl_[i] = {src[i].x, src[i].y};
  factors_ = std::make_unique<Factors>();
  Factors& f = *factors_;
  f.K.resize(n, n);
  Eigen::MatrixXd P(n, 3);
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const double dx = ctrl_[i].x - ctrl_[j].x, dy = ctrl_[i].y - ctrl_[j].y;
      f.K(i, j) = f.K(j, i) = phi_r2(dx * dx + dy * dy);
    }
    f.K(i, i) = 0;
    P.row(i) << 1, ctrl_[i].x, ctrl_[i].y;
  }
  // Solve the saddle-point system on the null space of P^T instead of as one indefinite
  // (n+3)^2 system: with P = [Q1 Q2] R, w = Q2 g and
  //   Q2^T (K + lambda I) Q2 g = Q2^T d,   R a = Q1^T (d - (K + lambda I) w).
  // phi is conditionally positive definite of order 2, so the reduced matrix is SPD for
  // distinct points and any lambda >= 0 (Cholesky; failure = coincident points), and this
  // stays well conditioned for huge lambda where the full system does not.
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(P);
  const Eigen::MatrixXd Q = qr.householderQ();
  f.Q1 = Q.leftCols(3);
  f.Q2 = Q.rightCols(n - 3);
  f.Kl = f.K;
  f.Kl.diagonal().array() += lambda;
  if (n > 3) {
    f.llt.compute(f.Q2.transpose() * f.Kl * f.Q2);
    if (f.llt.info() != Eigen::Success) bad("the system is singular (coincident control points)");
  }
  f.R = qr.matrixQR().topRows(3).triangularView<Eigen::Upper>();
}

TpsSystem::~TpsSystem() = default;
TpsSystem::TpsSystem(TpsSystem&&) noexcept = default;
TpsSystem& TpsSystem::operator=(TpsSystem&&) noexcept = default;

ThinPlateSpline::ThinPlateSpline(const std::vector<cv::Point2f>& src,
                                 const std::vector<cv::Point2f>& dst, double lambda) {
  if (src.size() != dst.size())
    bad(std::to_string(src.size()) + " source points but " + std::to_string(dst.size()) +
        " destination points");
  *this = ThinPlateSpline(TpsSystem(src, lambda), dst);
}

ThinPlateSpline::ThinPlateSpline(const TpsSystem& system, const std::vector<cv::Point2f>& dst) {
  const int n = system.size();
  if (static_cast<int>(dst.size()) != n)
    bad(std::to_string(n) + " source points but " + std::to_string(dst.size()) +
        " destination points");
  Eigen::MatrixXd d(n, 2);
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(dst[i].x) || !std::isfinite(dst[i].y))
      bad("control point " + std::to_string(i) + " is not finite");
    d.row(i) << dst[i].x, dst[i].y;
  }
  const TpsSystem::Factors& f = *system.factors_;
  Eigen::MatrixXd W = Eigen::MatrixXd::Zero(n, 2);
  if (n > 3) W = f.Q2 * f.llt.solve(f.Q2.transpose() * d);
  const Eigen::MatrixXd a =
      f.R.triangularView<Eigen::Upper>().solve(f.Q1.transpose() * (d - f.Kl * W));
  if (!W.allFinite() || !a.allFinite())
    bad("the solution is not finite (degenerate control points)");

  ctrl_ = system.points();
  w_.resize(n);
  for (int i = 0; i < n; ++i) w_[i] = {W(i, 0), W(i, 1)};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 2; ++c) affine_(r, c) = a(r, c);
  energy_ = (W.transpose() * f.K * W).trace();
}

cv::Point2f ThinPlateSpline::operator()(cv::Point2f p) const {
  const double x = p.x, y = p.y;
  double rx = affine_(0, 0) + affine_(1, 0) * x + affine_(2, 0) * y;
  double ry = affine_(0, 1) + affine_(1, 1) * x + affine_(2, 1) * y;
  for (size_t k = 0; k < ctrl_.size(); ++k) {
    const double dx = x - ctrl_[k].x, dy = y - ctrl_[k].y;
    const double f = phi_r2(dx * dx + dy * dy);
    rx += w_[k][0] * f;
    ry += w_[k][1] * f;
  }
  return {static_cast<float>(rx), static_cast<float>(ry)};
}

namespace {

// 0, step, 2 step, ... and the last index n - 1.
std::vector<int> nodes(int n, int step) {
  std::vector<int> v;
  for (int i = 0; i < n - 1; i += step) v.push_back(i);
  v.push_back(n - 1);
  return v;
}

// The nodes of map(size, step): checks the arguments, and returns the step it uses.
int map_nodes(cv::Size size, int step, std::vector<int>& nx, std::vector<int>& ny) {
  if (size.width <= 0 || size.height <= 0)
    throw std::invalid_argument("thin-plate spline: map size " + std::to_string(size.width) + "x" +
                                std::to_string(size.height) + " is empty");
  if (step < 1) throw std::invalid_argument("thin-plate spline: map step must be >= 1");
  if (size.width < 2 || size.height < 2) step = 1;  // no cell to interpolate in
  nx = nodes(size.width, step);
  ny = nodes(size.height, step);
  return step;
}

// r exactly at the nodes: the affine part, then `add_radial(j, y, ax, ay)` adds node row j's
// radial part. Rows in parallel.
template <class AddRadial>
cv::Mat2f at_nodes(const cv::Matx<double, 3, 2>& affine, const std::vector<int>& nx,
                   const std::vector<int>& ny, const AddRadial& add_radial) {
  const int cols = static_cast<int>(nx.size());
  cv::Mat2f exact(static_cast<int>(ny.size()), cols);
  cv::parallel_for_(cv::Range(0, exact.rows), [&](const cv::Range& rows) {
    std::vector<double> ax(cols), ay(cols);
    for (int j = rows.start; j < rows.end; ++j) {
      const double y = ny[j];
      for (int i = 0; i < cols; ++i) {
        const double x = nx[i];
        ax[i] = affine(0, 0) + affine(1, 0) * x + affine(2, 0) * y;
        ay[i] = affine(0, 1) + affine(1, 1) * x + affine(2, 1) * y;
      }
      add_radial(j, y, ax.data(), ay.data());
      auto* row = exact.ptr<cv::Vec2f>(j);
      for (int i = 0; i < cols; ++i)
        row[i] = {static_cast<float>(ax[i]), static_cast<float>(ay[i])};
    }
  });
  return exact;
}

// Every pixel of `size` from the exact values at the nodes, bilinearly: first along each node
// row to every column (once per node row, not per pixel row), then between the two node rows
// around each pixel row.
cv::Mat2f between_nodes(const cv::Mat2f& exact, const std::vector<int>& nx,
                        const std::vector<int>& ny, cv::Size size) {
  const int cols = static_cast<int>(nx.size());
  std::vector<int> cell_x(size.width);
  std::vector<float> wx1(size.width);
  for (int x = 0, c = 0; x < size.width; ++x) {
    while (c + 2 < cols && nx[c + 1] <= x) ++c;
    cell_x[x] = c;
    wx1[x] = float(x - nx[c]) / float(nx[c + 1] - nx[c]);
  }
  cv::Mat2f across(exact.rows, size.width);
  for (int j = 0; j < exact.rows; ++j) {
    const cv::Vec2f* node = exact.ptr<cv::Vec2f>(j);
    auto* row = across.ptr<cv::Vec2f>(j);
    for (int x = 0; x < size.width; ++x) {
      const int i = cell_x[x];
      const float a = wx1[x];
      row[x] = (1 - a) * node[i] + a * node[i + 1];
    }
  }
  cv::Mat2f out(size);
  const int n2 = 2 * size.width;
  for (int y = 0, c = 0; y < size.height; ++y) {
    while (c + 2 < exact.rows && ny[c + 1] <= y) ++c;
    const float wy = float(y - ny[c]) / float(ny[c + 1] - ny[c]);
    const float *top = across.ptr<float>(c), *bottom = across.ptr<float>(c + 1);
    float* row = out.ptr<float>(y);
    for (int i = 0; i < n2; ++i) row[i] = (1 - wy) * top[i] + wy * bottom[i];
  }
  return out;
}

}  // namespace

cv::Mat2f ThinPlateSpline::map(cv::Size size, int step) const {
  std::vector<int> nx, ny;
  step = map_nodes(size, step, nx, ny);
  const int n = static_cast<int>(ctrl_.size()), cols = static_cast<int>(nx.size());
  // Structure of arrays for the vectorised row kernel.
  std::vector<double> cx(n), cy(n), wx(n), wy(n), xs(nx.begin(), nx.end());
  for (int k = 0; k < n; ++k)
    cx[k] = ctrl_[k].x, cy[k] = ctrl_[k].y, wx[k] = w_[k][0], wy[k] = w_[k][1];
  const cv::Mat2f exact = at_nodes(affine_, nx, ny, [&](int, double y, double* ax, double* ay) {
    add_radial_row(cx.data(), cy.data(), wx.data(), wy.data(), n, y, xs.data(), cols, ax, ay);
  });
  return step == 1 ? exact : between_nodes(exact, nx, ny, size);
}

TpsNodes::TpsNodes(const TpsSystem& system, cv::Size size, int step)
    : ctrl_(system.points()), size_(size), step_(map_nodes(size, step, nx_, ny_)) {
  const int n = system.size(), cols = static_cast<int>(nx_.size());
  std::vector<double> cx(n), cy(n), xs(nx_.begin(), nx_.end());
  for (int k = 0; k < n; ++k) cx[k] = ctrl_[k].x, cy[k] = ctrl_[k].y;
  basis_.resize(ny_.size() * n * cols);
  for (size_t j = 0; j < ny_.size(); ++j)
    radial_row(cx.data(), cy.data(), n, ny_[j], xs.data(), cols, &basis_[j * n * cols]);
}

cv::Mat2f ThinPlateSpline::map(const TpsNodes& nodes) const {
  if (nodes.ctrl_ != ctrl_)
    throw std::invalid_argument("thin-plate spline: nodes made for other control points");
  const int n = static_cast<int>(ctrl_.size()), cols = static_cast<int>(nodes.nx_.size());
  std::vector<double> wx(n), wy(n);
  for (int k = 0; k < n; ++k) wx[k] = w_[k][0], wy[k] = w_[k][1];
  const cv::Mat2f exact =
      at_nodes(affine_, nodes.nx_, nodes.ny_, [&](int j, double, double* ax, double* ay) {
        add_basis_row(&nodes.basis_[j * n * cols], wx.data(), wy.data(), n, cols, ax, ay);
      });
  return nodes.step_ == 1 ? exact : between_nodes(exact, nodes.nx_, nodes.ny_, nodes.size_);
}

double ThinPlateSpline::bending_energy() const {
  return energy_;
}

}  // namespace persona
