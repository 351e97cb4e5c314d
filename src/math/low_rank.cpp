#include "math/low_rank.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Dense>

namespace persona {

Subspace low_rank_subspace(const Eigen::MatrixXf& M, int k) {
  const Eigen::Index n = M.rows(), p = M.cols();
  const Eigen::Index r = std::min(n, p);
  if (k < 1 || k > r)
    throw std::invalid_argument("low-rank subspace: rank " + std::to_string(k) +
                                " requested from a " + std::to_string(n) + " x " +
                                std::to_string(p) + " stack (at most " + std::to_string(r) + ")");
  if (!M.allFinite()) throw std::invalid_argument("low-rank subspace: the stack is not finite");

  // Eigen-decompose the smaller Gram matrix (n x n for a photo stack, n << p). The product
  // runs in float (Eigen's blocked GEMM, the only O(n^2 p) step); the eigen solve in double.
  const bool rows = n <= p;
  const Eigen::MatrixXd G = rows ? Eigen::MatrixXf(M * M.transpose()).cast<double>()
                                 : Eigen::MatrixXf(M.transpose() * M).cast<double>();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(G);
  if (es.info() != Eigen::Success)
    throw std::runtime_error("low-rank subspace: eigen decomposition did not converge");
  // Eigenvalues come ascending: reverse to largest first.
  Subspace s;
  s.singular_values.resize(r);
  for (Eigen::Index i = 0; i < r; ++i)
    s.singular_values(i) =
        static_cast<float>(std::sqrt(std::max(0.0, es.eigenvalues()(r - 1 - i))));
  Eigen::MatrixXd U(es.eigenvectors().rows(), k);
  for (int i = 0; i < k; ++i) U.col(i) = es.eigenvectors().col(es.eigenvectors().cols() - 1 - i);

  if (!rows) {
    s.basis = U.cast<float>();  // the right singular vectors directly
    return s;
  }
  // Right singular vectors v_i = M^T u_i / sigma_i. Re-orthonormalise (thin QR in double):
  // float rounding, and directions with sigma ~ 0 where M^T u_i carries no information
  // (any orthonormal completion spans the same projection of M).
  const Eigen::MatrixXd B = (M.transpose() * U.cast<float>()).cast<double>();
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(B);
  Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(p, k);
  for (int i = 0; i < k; ++i)
    if (Q.col(i).dot(B.col(i)) < 0) Q.col(i) = -Q.col(i);  // same sign as M^T u_i
  s.basis = Q.cast<float>();
  return s;
}

Eigen::MatrixXf project(const Subspace& s, const Eigen::MatrixXf& M) {
  if (M.cols() != s.basis.rows())
    throw std::invalid_argument("low-rank projection: rows of " + std::to_string(M.cols()) +
                                " pixels onto a subspace of " + std::to_string(s.basis.rows()));
  return (M * s.basis) * s.basis.transpose();
}

}  // namespace persona
