#pragma once
// A x = b for the n x n leading block of a small fixed-capacity system (n <= N), by Gaussian
// elimination with partial pivoting (Golub & Van Loan, Matrix Computations, alg. 3.4.1).
// Written for the quasi-static contact's reaction system, solved at every right-hand side with
// a size that changes with the contact's stick/slip modes: a plain loop over the active block
// costs a fraction of a general LU of the full capacity. A zero pivot (singular A) gives
// non-finite entries, which the caller's integrator reports as a step failure.
#include <cmath>
#include <utility>

namespace fiberstick::numerics {

// A (row-major, first n rows and columns used) and b are overwritten; x is returned in b.
template <int N>
void solve_small(double (&A)[N][N], double (&b)[N], int n) {
    for (int k = 0; k < n; ++k) {
        int p = k;
        double big = std::abs(A[k][k]);
        for (int i = k + 1; i < n; ++i)
            if (std::abs(A[i][k]) > big) big = std::abs(A[i][k]), p = i;
        if (p != k) {
            for (int j = k; j < n; ++j) std::swap(A[k][j], A[p][j]);
            std::swap(b[k], b[p]);
        }
        for (int i = k + 1; i < n; ++i) {
            const double l = A[i][k] / A[k][k];
            for (int j = k + 1; j < n; ++j) A[i][j] -= l * A[k][j];
            b[i] -= l * b[k];
        }
    }
    for (int i = n - 1; i >= 0; --i) {
        double s = b[i];
        for (int j = i + 1; j < n; ++j) s -= A[i][j] * b[j];
        b[i] = s / A[i][i];
    }
}

}  // namespace fiberstick::numerics
