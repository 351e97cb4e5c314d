// Rank-k subspace of a photo stack against a synthetic stack with known singular values.
#include <cmath>
#include <random>

#include <Eigen/Dense>
#include <catch2/catch.hpp>

#include "math/low_rank.hpp"

namespace {

// n x p matrix U diag(sv) V^T with random orthonormal U (n x k), V (p x k).
Eigen::MatrixXf synthetic(int n, int p, const std::vector<double>& sv, std::mt19937& rng,
                          Eigen::MatrixXd* V_out = nullptr) {
  std::normal_distribution<double> g;
  const int k = static_cast<int>(sv.size());
  Eigen::MatrixXd U = Eigen::MatrixXd::NullaryExpr(n, k, [&] { return g(rng); });
  Eigen::MatrixXd V = Eigen::MatrixXd::NullaryExpr(p, k, [&] { return g(rng); });
  U = Eigen::HouseholderQR<Eigen::MatrixXd>(U).householderQ() * Eigen::MatrixXd::Identity(n, k);
  V = Eigen::HouseholderQR<Eigen::MatrixXd>(V).householderQ() * Eigen::MatrixXd::Identity(p, k);
  if (V_out) *V_out = V;
  Eigen::VectorXd s = Eigen::Map<const Eigen::VectorXd>(sv.data(), k);
  return (U * s.asDiagonal() * V.transpose()).cast<float>();
}

}  // namespace

TEST_CASE("rank-4 subspace: singular values and basis of a rank-4 stack", "[low_rank]") {
  std::mt19937 rng(11);
  const std::vector<double> sv = {5000, 900, 400, 120};
  Eigen::MatrixXd V;
  const Eigen::MatrixXf M = synthetic(60, 20000, sv, rng, &V);
  const auto s = persona::low_rank_subspace(M, 4);
  REQUIRE(s.basis.rows() == 20000);
  REQUIRE(s.basis.cols() == 4);
  REQUIRE(s.singular_values.size() == 60);
  for (int i = 0; i < 4; ++i) CHECK(s.singular_values(i) == Approx(sv[i]).epsilon(1e-4));
  CHECK(s.singular_values(4) < 1e-3 * sv[0]);  // float rounding of an exact rank-4 stack
  // Orthonormal, and spanning the true right singular vectors.
  const Eigen::MatrixXd B = s.basis.cast<double>();
  CHECK((B.transpose() * B - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff() < 1e-5);
  for (int i = 0; i < 4; ++i) CHECK(std::abs(B.col(i).dot(V.col(i))) == Approx(1).margin(1e-4));
  // Projection of rank-4 data is the data.
  const Eigen::MatrixXf P = persona::project(s, M);
  CHECK((P - M).norm() / M.norm() < 1e-5);
}

TEST_CASE("rank-4 projection of a noisy stack removes the noise to its level", "[low_rank]") {
  std::mt19937 rng(12);
  const int n = 80, p = 30000;
  const std::vector<double> sv = {60000, 9000, 5000, 3000};
  const Eigen::MatrixXf clean = synthetic(n, p, sv, rng);
  std::normal_distribution<float> g(0, 0.5f);
  const Eigen::MatrixXf noise = Eigen::MatrixXf::NullaryExpr(n, p, [&] { return g(rng); });
  const Eigen::MatrixXf M = clean + noise;
  const auto s = persona::low_rank_subspace(M, 4);
  const Eigen::MatrixXf P = persona::project(s, M);
  // Projection error vs the clean data: the noise left inside the 4-D subspace plus the
  // subspace's own error, ~ sigma sqrt(4 (n + p)) -- far below the full noise sigma sqrt(n p).
  const double err = (P - clean).norm(), full = noise.norm();
  const double expected = 0.5 * std::sqrt(4.0 * (n + p));
  INFO("projection error " << err << ", noise " << full << ", expected ~" << expected);
  CHECK(err < 1.5 * expected);
  CHECK(err > 0.5 * expected);  // it is the noise level, not zero: the test can tell
  CHECK(err < 0.3 * full);      // sqrt(4 (n + p) / (n p)) = 0.22 of the noise remains
  // Residual of the data itself is the noise outside the subspace.
  CHECK((M - P).norm() == Approx(std::sqrt(full * full - expected * expected)).epsilon(0.01));
  // Singular values of the signal are recovered to the noise level (sigma^2 p / s bias).
  for (int i = 0; i < 4; ++i) CHECK(s.singular_values(i) == Approx(sv[i]).epsilon(0.01));
  // The rest are the noise's, ~ sigma (sqrt(p) + sqrt(n)).
  CHECK(s.singular_values(4) == Approx(0.5 * (std::sqrt(p) + std::sqrt(n))).epsilon(0.1));
}

TEST_CASE("low-rank subspace: wide-or-tall stacks and bad ranks", "[low_rank]") {
  std::mt19937 rng(13);
  const Eigen::MatrixXf M = synthetic(50, 30, {100, 50, 20, 10}, rng);  // more photos than pixels
  const auto s = persona::low_rank_subspace(M, 4);
  CHECK(s.singular_values.size() == 30);
  CHECK(s.singular_values(3) == Approx(10).epsilon(1e-3));
  CHECK((persona::project(s, M) - M).norm() / M.norm() < 1e-5);
  CHECK_THROWS_AS(persona::low_rank_subspace(M, 31), std::invalid_argument);
  CHECK_THROWS_AS(persona::low_rank_subspace(M, 0), std::invalid_argument);
  CHECK_THROWS_AS(persona::project(s, Eigen::MatrixXf::Zero(3, 29)), std::invalid_argument);
}
