#include "math/photometric_stereo.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <Eigen/Dense>

#include "math/low_rank.hpp"

namespace persona {

namespace {

// A pixel needs this many in-range observations for its 4-vector S_j to be estimated with
// some redundancy; below it the pixel keeps the prior normal.
constexpr int kMinObservations = 6;
// Weighted alternating least squares stops when the weighted residual improves by less.
constexpr int kMaxAlsIterations = 30;
constexpr double kAlsTolerance = 1e-5;

[[noreturn]] void bad(const std::string& what) {
  throw std::invalid_argument("photometric stereo: " + what);
}

}  // namespace

PhotometricStereoResult photometric_stereo(const std::vector<cv::Mat1f>& images,
                                           const cv::Mat1b& mask, const cv::Mat3f& prior_normals,
                                           const PhotometricStereoParams& params) {
  const int n = static_cast<int>(images.size());
  if (n < 4) bad("needs at least 4 images for a rank-4 factorisation, got " + std::to_string(n));
  const cv::Size size = mask.size();
  if (prior_normals.size() != size) bad("prior normals and mask differ in size");
  for (int i = 0; i < n; ++i)
    if (images[i].size() != size)
      bad("image " + std::to_string(i) + " is " + std::to_string(images[i].cols) + "x" +
          std::to_string(images[i].rows) + ", the mask " + std::to_string(size.width) + "x" +
          std::to_string(size.height));
  if (!(params.min_intensity < params.max_intensity)) bad("min_intensity >= max_intensity");

  PhotometricStereoResult res;
  res.normals = prior_normals.clone();
  res.albedo = cv::Mat1f(size, 0.f);
  std::vector<cv::Point> all;
  cv::findNonZero(mask, all);

  // Shadows and highlights break the Lambertian rank-4 model: such entries are left out
  // (weight 0) of the factorisation, which is then a weighted low-rank fit. Pixels with
  // too few usable observations are not factorised at all.
  std::vector<cv::Point> px;
  px.reserve(all.size());
  for (const auto& q : all) {
    int valid = 0;
    for (int i = 0; i < n; ++i) {
      const float v = images[i](q);
      valid += std::isfinite(v) && v >= params.min_intensity && v <= params.max_intensity;
    }
    if (valid >= kMinObservations) px.push_back(q);
  }
  const int p = static_cast<int>(px.size());
  if (p < 16) bad("only " + std::to_string(p) + " mask pixels have enough unshadowed observations");

  Eigen::MatrixXf M(n, p);
  Eigen::MatrixXf Wt(n, p);  // 1 = observed, 0 = left out
  for (int j = 0; j < p; ++j) {
    double sum = 0;
    int cnt = 0;
    for (int i = 0; i < n; ++i) {
      const float v = images[i](px[j]);
      const bool ok = std::isfinite(v) && v >= params.min_intensity && v <= params.max_intensity;
      M(i, j) = ok ? v : 0.f;
      Wt(i, j) = ok ? 1.f : 0.f;
      if (ok) sum += v, ++cnt;
    }
    // Start the missing entries at the pixel's mean: a neutral guess for the SVD below.
    const float mean = static_cast<float>(sum / cnt);
    for (int i = 0; i < n; ++i)
      if (Wt(i, j) == 0) M(i, j) = mean;
  }
  const bool missing = Wt.minCoeff() == 0;

  // Rank-4 factorisation M ~ L S of the (filled) stack; its spectrum gives the conditioning.
  const Subspace sub = low_rank_subspace(M, 4);
  res.singular_values = sub.singular_values;
  // sigma_4 / sigma_1: the weakest lighting direction relative to the mean image. (sigma_4 /
  // sigma_2 fails exactly where it matters: one fixed light plus noise has sigma_2..4 all
  // at the noise floor, so their ratio is ~1.)
  res.conditioning = sub.singular_values(0) > 0
                         ? double(sub.singular_values(3)) / double(sub.singular_values(0))
                         : 0.0;
  Eigen::MatrixXd L = (M * sub.basis).cast<double>();        // n x 4
  Eigen::MatrixXd S = sub.basis.transpose().cast<double>();  // 4 x p

  if (missing) {
    // Weighted alternating least squares: only the observed entries count. Each step is a
    // 4 x 4 normal-equation solve per pixel (S) or per photo (L); the residual decreases
    // monotonically. Pixels whose observations do not pin down S_j keep the previous value.
    double prev = std::numeric_limits<double>::infinity();
    for (int it = 0; it < kMaxAlsIterations; ++it) {
      cv::parallel_for_(cv::Range(0, p), [&](const cv::Range& r) {
        for (int j = r.start; j < r.end; ++j) {
          Eigen::Matrix4d A = Eigen::Matrix4d::Zero();
          Eigen::Vector4d b = Eigen::Vector4d::Zero();
          for (int i = 0; i < n; ++i)
            if (Wt(i, j) != 0) {
              const Eigen::Vector4d l = L.row(i).transpose();
              A.selfadjointView<Eigen::Lower>().rankUpdate(l);
              b += double(M(i, j)) * l;
            }
          const Eigen::LDLT<Eigen::Matrix4d> ldlt(A.selfadjointView<Eigen::Lower>());
          if (ldlt.info() == Eigen::Success && ldlt.isPositive() &&
              ldlt.vectorD().minCoeff() > 1e-12 * ldlt.vectorD().maxCoeff())
            S.col(j) = ldlt.solve(b);
        }
      });
      for (int i = 0; i < n; ++i) {
        Eigen::Matrix4d A = Eigen::Matrix4d::Zero();
        Eigen::Vector4d b = Eigen::Vector4d::Zero();
        for (int j = 0; j < p; ++j)
          if (Wt(i, j) != 0) {
            const Eigen::Vector4d s = S.col(j);
            A.selfadjointView<Eigen::Lower>().rankUpdate(s);
            b += double(M(i, j)) * s;
          }
        const Eigen::LDLT<Eigen::Matrix4d> ldlt(A.selfadjointView<Eigen::Lower>());
        if (ldlt.info() == Eigen::Success) L.row(i) = ldlt.solve(b).transpose();
      }
      const double err =
          ((L * S).cast<float>() - M).cwiseProduct(Wt).squaredNorm() / std::max(1.f, Wt.sum());
      if (std::isfinite(prev) && prev - err <= kAlsTolerance * prev) break;
      prev = err;
    }
  }

  // Resolve the 4 x 4 ambiguity M = (L A^-1)(A S), A S ~ rho [1, n_prior], by least squares
  // in two linear steps that need no albedo guess:
  // 1. the normal rows B (3 x 4): B s_j parallel to n_j, i.e. min sum_j |n_j x B s_j|^2 over
  //    sum_j |B s_j|^2 = 1 -- the smallest generalised eigenvector of
  //    sum_j (I - n_j n_j^T) (x) s_j s_j^T (12 x 12);
  //    the residual of each pixel is rho_j sin(angle), so brighter pixels count more;
  // 2. the ambient row a (1 x 4): a s_j ~ rho_j = |B s_j|, ordinary least squares.
  // (Fitting all of A S to rho_prior [1, n_prior] with rho_prior from the mean image biases A
  // by the shading left in the mean, and re-estimating rho converges only slowly.)
  std::vector<Eigen::Vector3d> nprior(p);
  for (int j = 0; j < p; ++j) {
    const cv::Vec3f q = prior_normals(px[j]);
    const Eigen::Vector3d v(q[0], q[1], q[2]);
    nprior[j] = v.norm() > 0 ? Eigen::Vector3d(v.normalized()) : Eigen::Vector3d(0, 0, 1);
  }
  Eigen::Matrix<double, 12, 12> Q = Eigen::Matrix<double, 12, 12>::Zero();
  {
    // sum_j P_j (x) s_j s_j^T with P_j = I - n_j n_j^T: accumulate the 6 distinct 3 x 3
    // coefficients' 4 x 4 blocks.
    std::array<Eigen::Matrix4d, 9> blk;
    for (auto& m : blk) m.setZero();
    for (int j = 0; j < p; ++j) {
      const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - nprior[j] * nprior[j].transpose();
      const Eigen::Vector4d sj = S.col(j);
      const Eigen::Matrix4d ss = sj * sj.transpose();
      for (int r = 0; r < 3; ++r)
        for (int c = r; c < 3; ++c) blk[r * 3 + c] += P(r, c) * ss;
    }
    for (int r = 0; r < 3; ++r)
      for (int c = r; c < 3; ++c) {
        Q.block<4, 4>(4 * r, 4 * c) = blk[r * 3 + c];
        Q.block<4, 4>(4 * c, 4 * r) = blk[r * 3 + c].transpose();
      }
  }
  // Normalised in the data's own metric, sum_j |B s_j|^2 = 1 (R = I (x) S S^T), so the
  // objective is the rho^2-weighted mean sin^2 of the angle to the prior; normalising |B|
  // instead lets B hide in the stack's weakest direction, where every |B s_j| is small.
  const Eigen::Matrix4d SSt = S * S.transpose();
  Eigen::Matrix<double, 12, 12> R = Eigen::Matrix<double, 12, 12>::Zero();
  for (int r = 0; r < 3; ++r) R.block<4, 4>(4 * r, 4 * r) = SSt;
  const Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::Matrix<double, 12, 12>> qe(Q, R);
  if (qe.info() != Eigen::Success)
    throw std::runtime_error("photometric stereo: the ambiguity fit did not converge");
  Eigen::Matrix<double, 3, 4> B;
  for (int r = 0; r < 3; ++r) B.row(r) = qe.eigenvectors().col(0).segment<4>(4 * r).transpose();
  const Eigen::MatrixXd BS = B * S;  // 3 x p, rho n up to scale
  double agree = 0;
  for (int j = 0; j < p; ++j) agree += nprior[j].dot(BS.col(j));
  if (agree < 0) B = -B;
  const Eigen::VectorXd rho = (B * S).colwise().norm().transpose();
  const Eigen::Vector4d a0 = SSt.ldlt().solve(S * rho);
  Eigen::Matrix4d A;
  A.row(0) = a0.transpose();
  A.bottomRows(3) = B;
  const Eigen::MatrixXd AS = A * S;
  const double albedo_scale = 1.0 / std::max(1e-30, AS.bottomRows(3).colwise().norm().mean());
  for (int j = 0; j < p; ++j) {
    const Eigen::Vector3d g = AS.block<3, 1>(1, j);
    const double len = g.norm();
    if (len > 0)
      res.normals(px[j]) = cv::Vec3f(float(g(0) / len), float(g(1) / len), float(g(2) / len));
    res.albedo(px[j]) = static_cast<float>(len * albedo_scale);
  }
  // Lights in the resolved frame, for albedo relative to 1: I = lights (albedo [1, n]).
  const Eigen::FullPivLU<Eigen::Matrix4d> lu(A);
  res.lights = (L * lu.inverse() / albedo_scale).cast<float>();

  // Mask pixels left out: prior normal, albedo fitted to their observations under the lights.
  std::vector<uchar> done(size.area(), 0);
  for (const auto& q : px) done[q.y * size.width + q.x] = 1;
  for (const auto& q : all) {
    if (done[q.y * size.width + q.x]) continue;
    const cv::Vec3f nn = prior_normals(q);
    double num = 0, den = 0;
    for (int i = 0; i < n; ++i) {
      const double v = images[i](q);
      if (!std::isfinite(v)) continue;
      const double shade = std::max(0.0, double(res.lights(i, 0)) + res.lights(i, 1) * nn[0] +
                                             res.lights(i, 2) * nn[1] + res.lights(i, 3) * nn[2]);
      num += shade * v, den += shade * shade;
    }
    res.albedo(q) = den > 0 ? static_cast<float>(num / den) : 0.f;
  }
  return res;
}

}  // namespace persona
