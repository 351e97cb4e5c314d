// Low-rank appearance subspaces of photo stacks ([14], [15]: rank 4).
#pragma once

#include <Eigen/Core>

namespace persona {

/// The rank-k uncentred subspace spanned by the rows of M (n photos x p pixels): the
/// model M ~ L S of a Lambertian face under varying light ([14]).
struct Subspace {
  Eigen::MatrixXf basis;            ///< p x k, orthonormal columns
  Eigen::VectorXf singular_values;  ///< of M, largest first (all min(n, p) of them)
};

/// Computes it through the n x n Gram matrix (n << p). Throws std::invalid_argument when
/// k exceeds the rank the stack can have (k > min(n, p)).
Subspace low_rank_subspace(const Eigen::MatrixXf& M, int k);

/// Rows of M projected onto the subspace (n x p).
Eigen::MatrixXf project(const Subspace& s, const Eigen::MatrixXf& M);

}  // namespace persona
