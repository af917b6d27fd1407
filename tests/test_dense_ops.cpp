// The compiled dense matrix and dense linear solver operations (src/numerics/dense_ops.*)
// against the library's, bit for bit: LU factors, pivots and solutions (also of a singular
// matrix's flag), A = cA + I, A = cA + B, copies, zeroing and products, and clones keeping them.
#include "numerics/dense_ops.hpp"
#include "numerics/serial_vector_ops.hpp"

#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <gtest/gtest.h>

#include <cstring>
#include <random>

namespace {

namespace d = fiberstick::sundials::detail;

struct Ctx {
    SUNContext ctx = nullptr;
    Ctx() { SUNContext_Create(nullptr, &ctx); }
    ~Ctx() { SUNContext_Free(&ctx); }
};

// A matrix, two vectors and a dense solver, with the library's operations or ours.
struct System {
    SUNMatrix A, B;
    N_Vector x, b;
    SUNLinearSolver S;
    System(SUNContext ctx, sunindextype n, bool ours, unsigned seed) {
        A = SUNDenseMatrix(n, n, ctx), B = SUNDenseMatrix(n, n, ctx);
        x = N_VNew_Serial(n, ctx), b = N_VNew_Serial(n, ctx);
        if (ours) d::install_dense_matrix_ops(A), d::install_dense_matrix_ops(B), d::install_serial_ops(x), d::install_serial_ops(b);
        S = SUNLinSol_Dense(x, A, ctx);
        if (ours) d::install_dense_solver_ops(S);
        std::mt19937_64 rng(seed);
        std::uniform_real_distribution<double> u(-1.0, 1.0);
        for (sunindextype j = 0; j < n; ++j) {
            NV_Ith_S(b, j) = u(rng), NV_Ith_S(x, j) = u(rng);
            for (sunindextype i = 0; i < n; ++i) SM_ELEMENT_D(A, i, j) = u(rng), SM_ELEMENT_D(B, i, j) = u(rng);
        }
    }
    ~System() {
        SUNLinSolFree(S);
        SUNMatDestroy(A), SUNMatDestroy(B);
        N_VDestroy(x), N_VDestroy(b);
    }
};

bool same(SUNMatrix P, SUNMatrix Q) {
    return std::memcmp(SM_DATA_D(P), SM_DATA_D(Q), sizeof(double) * std::size_t(SM_LDATA_D(P))) == 0;
}
bool same(N_Vector p, N_Vector q) {
    return std::memcmp(NV_DATA_S(p), NV_DATA_S(q), sizeof(double) * std::size_t(NV_LENGTH_S(p))) == 0;
}

class DenseOps : public ::testing::TestWithParam<sunindextype> {
protected:
    Ctx c;
};

TEST_P(DenseOps, LuFactorsAndSolutionsAreTheLibrarys) {
    const sunindextype n = GetParam();
    for (unsigned seed : {1u, 2u, 3u}) {
        System lib(c.ctx, n, false, seed), ours(c.ctx, n, true, seed);
        if (seed == 2 && n > 1) SM_ELEMENT_D(lib.A, 0, 0) = SM_ELEMENT_D(ours.A, 0, 0) = 0.0;  // forces a row swap
        // the Newton matrix CVODE factors: I - gamma J
        EXPECT_EQ(SUNMatScaleAddI(-0.37, lib.A), SUNMatScaleAddI(-0.37, ours.A));
        EXPECT_TRUE(same(lib.A, ours.A));
        EXPECT_EQ(SUNLinSolSetup(lib.S, lib.A), SUNLinSolSetup(ours.S, ours.A));
        EXPECT_TRUE(same(lib.A, ours.A)) << "LU factors, n = " << n;
        const auto pivots = [](SUNLinearSolver S) { return static_cast<SUNLinearSolverContent_Dense>(S->content)->pivots; };
        EXPECT_EQ(std::memcmp(pivots(lib.S), pivots(ours.S), sizeof(sunindextype) * std::size_t(n)), 0);
        EXPECT_EQ(SUNLinSolSolve(lib.S, lib.A, lib.x, lib.b, 0.0), SUNLinSolSolve(ours.S, ours.A, ours.x, ours.b, 0.0));
        EXPECT_TRUE(same(lib.x, ours.x)) << "solution, n = " << n;
        EXPECT_EQ(SUNLinSolLastFlag(lib.S), SUNLinSolLastFlag(ours.S));
    }
}

TEST_P(DenseOps, SingularMatrixGivesTheSameFlag) {
    const sunindextype n = GetParam();
    System lib(c.ctx, n, false, 7), ours(c.ctx, n, true, 7);
    for (sunindextype i = 0; i < n; ++i) SM_ELEMENT_D(lib.A, i, n - 1) = SM_ELEMENT_D(ours.A, i, n - 1) = 0.0;
    EXPECT_EQ(SUNLinSolSetup(lib.S, lib.A), SUNLinSolSetup(ours.S, ours.A));
    EXPECT_EQ(SUNLinSolLastFlag(lib.S), SUNLinSolLastFlag(ours.S));
    EXPECT_GT(SUNLinSolLastFlag(ours.S), 0);
}

TEST_P(DenseOps, MatrixOperations) {
    const sunindextype n = GetParam();
    System lib(c.ctx, n, false, 11), ours(c.ctx, n, true, 11);
    EXPECT_EQ(SUNMatScaleAdd(2.5, lib.A, lib.B), SUNMatScaleAdd(2.5, ours.A, ours.B));
    EXPECT_TRUE(same(lib.A, ours.A));
    EXPECT_EQ(SUNMatMatvec(lib.A, lib.b, lib.x), SUNMatMatvec(ours.A, ours.b, ours.x));
    EXPECT_TRUE(same(lib.x, ours.x));
    EXPECT_EQ(SUNMatCopy(lib.A, lib.B), SUNMatCopy(ours.A, ours.B));
    EXPECT_TRUE(same(lib.B, ours.B));
    EXPECT_EQ(SUNMatZero(lib.A), SUNMatZero(ours.A));
    EXPECT_TRUE(same(lib.A, ours.A));
    SUNMatrix C = SUNMatClone(ours.A);
    EXPECT_EQ(C->ops->scaleaddi, ours.A->ops->scaleaddi);
    EXPECT_EQ(SUNMatGetID(C), SUNMATRIX_DENSE);
    SUNMatDestroy(C);
}

INSTANTIATE_TEST_SUITE_P(Sizes, DenseOps, ::testing::Values(1, 4, 6, 13));

}  // namespace
