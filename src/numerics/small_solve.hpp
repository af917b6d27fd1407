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

// The elimination of the leading n x n block; Nb > 0: n = Nb known at compile time (loops the
// compiler unrolls).
template <int Nb, int N>
void solve_block(double (&A)[N][N], double (&b)[N], int n = Nb) {
    if constexpr (Nb > 0) n = Nb;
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

// A (row-major, first n rows and columns used) and b are overwritten; x is returned in b.
// (Dispatched to the block's size: the same operations in the same order for every n.)
template <int N>
void solve_small(double (&A)[N][N], double (&b)[N], int n) {
    switch (n) {
        case 0: return;
        case 1: return solve_block<1>(A, b);
        case 2: if constexpr (N >= 2) return solve_block<2>(A, b); break;
        case 3: if constexpr (N >= 3) return solve_block<3>(A, b); break;
        case 4: if constexpr (N >= 4) return solve_block<4>(A, b); break;
        case 5: if constexpr (N >= 5) return solve_block<5>(A, b); break;
        case 6: if constexpr (N >= 6) return solve_block<6>(A, b); break;
        default: break;
    }
    solve_block<0>(A, b, n);
}

}  // namespace fiberstick::numerics
