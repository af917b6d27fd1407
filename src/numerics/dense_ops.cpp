#include "numerics/dense_ops.hpp"

#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <cmath>

// Each operation follows SUNDIALS 6.4's sunmatrix_dense.c, sunlinsol_dense.c and
// sundials_dense.c (denseGETRF/denseGETRS) step by step; tests/test_dense_ops.cpp compares them
// with the library's bit for bit.
namespace fiberstick::sundials::detail {
namespace {

using Index = sunindextype;

int zero(SUNMatrix A) {
    double* d = SM_DATA_D(A);
    const Index n = SM_LDATA_D(A);
    for (Index i = 0; i < n; ++i) d[i] = 0.0;
    return SUNMAT_SUCCESS;
}

bool same_shape(SUNMatrix A, SUNMatrix B) {
    return SUNMatGetID(B) == SUNMATRIX_DENSE && SM_ROWS_D(A) == SM_ROWS_D(B) && SM_COLUMNS_D(A) == SM_COLUMNS_D(B);
}

int copy(SUNMatrix A, SUNMatrix B) {  // B = A
    if (!same_shape(A, B)) return SUNMAT_ILL_INPUT;
    const Index m = SM_ROWS_D(A), n = SM_COLUMNS_D(A);
    for (Index j = 0; j < n; ++j) {
        const double* a = SM_COLUMN_D(A, j);
        double* b = SM_COLUMN_D(B, j);
        for (Index i = 0; i < m; ++i) b[i] = a[i];
    }
    return SUNMAT_SUCCESS;
}

int scale_add(double c, SUNMatrix A, SUNMatrix B) {  // A = c A + B
    if (!same_shape(A, B)) return SUNMAT_ILL_INPUT;
    const Index m = SM_ROWS_D(A), n = SM_COLUMNS_D(A);
    for (Index j = 0; j < n; ++j) {
        double* a = SM_COLUMN_D(A, j);
        const double* b = SM_COLUMN_D(B, j);
        for (Index i = 0; i < m; ++i) a[i] = c * a[i] + b[i];
    }
    return SUNMAT_SUCCESS;
}

int scale_add_identity(double c, SUNMatrix A) {  // A = c A + I
    const Index m = SM_ROWS_D(A), n = SM_COLUMNS_D(A);
    for (Index j = 0; j < n; ++j) {
        double* a = SM_COLUMN_D(A, j);
        for (Index i = 0; i < m; ++i) {
            a[i] *= c;
            if (i == j) a[i] += 1.0;
        }
    }
    return SUNMAT_SUCCESS;
}

int matvec(SUNMatrix A, N_Vector x, N_Vector y) {  // y = A x
    const Index m = SM_ROWS_D(A), n = SM_COLUMNS_D(A);
    if (N_VGetLength(x) != n || N_VGetLength(y) != m) return SUNMAT_ILL_INPUT;
    const double* xd = N_VGetArrayPointer(x);
    double* yd = N_VGetArrayPointer(y);
    if (!xd || !yd || xd == yd) return SUNMAT_MEM_FAIL;
    for (Index i = 0; i < m; ++i) yd[i] = 0.0;
    for (Index j = 0; j < n; ++j) {
        const double* a = SM_COLUMN_D(A, j);
        for (Index i = 0; i < m; ++i) yd[i] += a[i] * xd[j];
    }
    return SUNMAT_SUCCESS;
}

SUNMatrix clone(SUNMatrix A) {
    SUNMatrix B = SUNMatClone_Dense(A);
    if (B) install_dense_matrix_ops(B);
    return B;
}

// LU with partial pivoting by columns (the pivot: the first largest |a_ik|); returns k + 1 at
// a zero pivot in column k, else 0.
Index lu_factor(double** a, Index m, Index n, Index* p) {
    for (Index k = 0; k < n; ++k) {
        double* col_k = a[k];
        Index l = k;
        for (Index i = k + 1; i < m; ++i)
            if (std::fabs(col_k[i]) > std::fabs(col_k[l])) l = i;
        p[k] = l;
        if (col_k[l] == 0.0) return k + 1;
        if (l != k)
            for (Index i = 0; i < n; ++i) {
                const double t = a[i][l];
                a[i][l] = a[i][k];
                a[i][k] = t;
            }
        const double mult = 1.0 / col_k[k];
        for (Index i = k + 1; i < m; ++i) col_k[i] *= mult;
        for (Index j = k + 1; j < n; ++j) {
            double* col_j = a[j];
            const double a_kj = col_j[k];
            if (a_kj != 0.0)
                for (Index i = k + 1; i < m; ++i) col_j[i] -= a_kj * col_k[i];
        }
    }
    return 0;
}

void lu_solve(double** a, Index n, const Index* p, double* b) {
    for (Index k = 0; k < n; ++k) {
        const Index pk = p[k];
        if (pk != k) {
            const double t = b[k];
            b[k] = b[pk];
            b[pk] = t;
        }
    }
    for (Index k = 0; k < n - 1; ++k) {
        const double* col_k = a[k];
        for (Index i = k + 1; i < n; ++i) b[i] -= col_k[i] * b[k];
    }
    for (Index k = n - 1; k > 0; --k) {
        const double* col_k = a[k];
        b[k] /= col_k[k];
        for (Index i = 0; i < k; ++i) b[i] -= col_k[i] * b[k];
    }
    b[0] /= a[0][0];
}

SUNLinearSolverContent_Dense content(SUNLinearSolver S) { return static_cast<SUNLinearSolverContent_Dense>(S->content); }

int setup(SUNLinearSolver S, SUNMatrix A) {
    if (!S || !A) return SUNLS_MEM_NULL;
    if (SUNMatGetID(A) != SUNMATRIX_DENSE) return content(S)->last_flag = SUNLS_ILL_INPUT;
    double** cols = SUNDenseMatrix_Cols(A);
    Index* pivots = content(S)->pivots;
    if (!cols || !pivots) return content(S)->last_flag = SUNLS_MEM_FAIL;
    content(S)->last_flag = lu_factor(cols, SUNDenseMatrix_Rows(A), SUNDenseMatrix_Columns(A), pivots);
    return content(S)->last_flag > 0 ? SUNLS_LUFACT_FAIL : SUNLS_SUCCESS;
}

int solve(SUNLinearSolver S, SUNMatrix A, N_Vector x, N_Vector b, double) {
    if (!S || !A || !x || !b) return SUNLS_MEM_NULL;
    N_VScale(1.0, b, x);
    double** cols = SUNDenseMatrix_Cols(A);
    double* xd = N_VGetArrayPointer(x);
    Index* pivots = content(S)->pivots;
    if (!cols || !xd || !pivots) return content(S)->last_flag = SUNLS_MEM_FAIL;
    lu_solve(cols, SUNDenseMatrix_Rows(A), pivots, xd);
    return content(S)->last_flag = SUNLS_SUCCESS;
}

}  // namespace

void install_dense_matrix_ops(SUNMatrix A) noexcept {
    A->ops->zero = zero;
    A->ops->copy = copy;
    A->ops->scaleadd = scale_add;
    A->ops->scaleaddi = scale_add_identity;
    A->ops->matvec = matvec;
    A->ops->clone = clone;
}

void install_dense_solver_ops(SUNLinearSolver S) noexcept {
    S->ops->setup = setup;
    S->ops->solve = solve;
}

}  // namespace fiberstick::sundials::detail
