// The small dense solve (src/numerics/small_solve.hpp) against the residual of the system and
// against Eigen's LU, for every block size up to its capacity, with pivoting forced.
#include "numerics/small_solve.hpp"

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

using fiberstick::numerics::solve_small;

TEST(SmallSolve, MatchesEigenLuForEveryBlockSize) {
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (int n = 1; n <= 6; ++n) {
        for (int trial = 0; trial < 200; ++trial) {
            Eigen::MatrixXd M(n, n);
            Eigen::VectorXd r(n);
            for (int i = 0; i < n; ++i) {
                r[i] = u(rng);
                for (int j = 0; j < n; ++j) M(i, j) = u(rng);
            }
            if (n > 1 && trial % 2 == 0) M(0, 0) = 0.0;  // needs a row swap
            double A[6][6], b[6];
            for (int i = 0; i < n; ++i) {
                b[i] = r[i];
                for (int j = 0; j < n; ++j) A[i][j] = M(i, j);
            }
            for (int i = n; i < 6; ++i) b[i] = 12345.0;  // outside the block: untouched
            solve_small(A, b, n);
            const Eigen::VectorXd x = Eigen::Map<Eigen::VectorXd>(b, n);
            const Eigen::VectorXd ref = M.partialPivLu().solve(r);
            const double cond = M.norm() * M.inverse().norm();
            EXPECT_LE((M * x - r).norm(), 1e-13 * cond * (1.0 + r.norm())) << "n = " << n;
            EXPECT_LE((x - ref).norm(), 1e-12 * cond * (1.0 + ref.norm())) << "n = " << n;
            for (int i = n; i < 6; ++i) EXPECT_EQ(b[i], 12345.0);
        }
    }
}

TEST(SmallSolve, PermutationNeedsPivoting) {
    // [[0, 1], [1, 0]] x = (2, 3): without a row swap the first pivot is zero
    double A[2][2] = {{0.0, 1.0}, {1.0, 0.0}}, b[2] = {2.0, 3.0};
    solve_small(A, b, 2);
    EXPECT_EQ(b[0], 3.0);
    EXPECT_EQ(b[1], 2.0);
}

TEST(SmallSolve, SingularSystemGivesNonFiniteValues) {
    double A[2][2] = {{1.0, 2.0}, {2.0, 4.0}}, b[2] = {1.0, 1.0};
    solve_small(A, b, 2);
    EXPECT_FALSE(std::isfinite(b[0]) && std::isfinite(b[1]));
}
