// The compiled serial vector operations (src/numerics/serial_vector_ops.*) against the library's:
// every operation, every special case of its coefficients and aliasing, bit for bit. The fused and
// vector-array operations are compared with the generic fallbacks CVODE used before (loops of
// single library operations), which is what keeps every result of the program unchanged.
#include "numerics/serial_vector_ops.hpp"

#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>

#include <gtest/gtest.h>

#include <cstring>
#include <functional>
#include <random>
#include <vector>

namespace {

struct Ctx {
    SUNContext ctx = nullptr;
    Ctx() { SUNContext_Create(nullptr, &ctx); }
    ~Ctx() { SUNContext_Free(&ctx); }
};

// A set of k vectors of length n, with the library's operations or ours, same contents.
struct Vectors {
    std::vector<N_Vector> v;
    Vectors(SUNContext ctx, int k, sunindextype n, bool ours, unsigned seed) {
        std::mt19937_64 rng(seed);
        std::uniform_real_distribution<double> u(-2.0, 2.0);
        for (int i = 0; i < k; ++i) {
            N_Vector x = N_VNew_Serial(n, ctx);
            if (ours) fiberstick::sundials::detail::install_serial_ops(x);
            for (sunindextype j = 0; j < n; ++j) NV_Ith_S(x, j) = (j % 5 == 3) ? 0.0 : u(rng);  // some zeros
            v.push_back(x);
        }
    }
    ~Vectors() {
        for (N_Vector x : v) N_VDestroy(x);
    }
    N_Vector operator[](int i) const { return v[std::size_t(i)]; }
};

bool same_bits(const Vectors& a, const Vectors& b) {
    for (std::size_t i = 0; i < a.v.size(); ++i) {
        const sunindextype n = NV_LENGTH_S(a.v[i]);
        if (std::memcmp(NV_DATA_S(a.v[i]), NV_DATA_S(b.v[i]), sizeof(double) * std::size_t(n)) != 0) return false;
    }
    return true;
}
bool same_bits(double x, double y) { return std::memcmp(&x, &y, sizeof x) == 0; }

class SerialVectorOps : public ::testing::TestWithParam<sunindextype> {
protected:
    Ctx c;
    // Runs f on the library's vectors and on ours (same contents) and compares all vectors and the
    // returned value bitwise.
    void check(const char* what, const std::function<double(const Vectors&)>& f, int k = 4) {
        const sunindextype n = GetParam();
        Vectors lib(c.ctx, k, n, false, 17), ours(c.ctx, k, n, true, 17);
        const double r_lib = f(lib), r_ours = f(ours);
        EXPECT_TRUE(same_bits(r_lib, r_ours)) << what << ": " << r_lib << " vs " << r_ours << " (n = " << n << ")";
        EXPECT_TRUE(same_bits(lib, ours)) << what << " (n = " << n << ")";
    }
};

const double kCoefficients[] = {1.0, -1.0, 0.0, 0.3, -0.3, 2.5, -2.5};

TEST_P(SerialVectorOps, LinearSumEveryCaseAndAliasing) {
    for (double a : kCoefficients)
        for (double b : kCoefficients) {
            const std::string w = "linear sum a=" + std::to_string(a) + " b=" + std::to_string(b);
            check((w + " z distinct").c_str(), [&](const Vectors& v) { N_VLinearSum(a, v[0], b, v[1], v[2]); return 0.0; });
            check((w + " z = y").c_str(), [&](const Vectors& v) { N_VLinearSum(a, v[0], b, v[1], v[1]); return 0.0; });
            check((w + " z = x").c_str(), [&](const Vectors& v) { N_VLinearSum(a, v[0], b, v[1], v[0]); return 0.0; });
        }
}

TEST_P(SerialVectorOps, ElementwiseOperations) {
    for (double c : kCoefficients) {
        check("scale", [&](const Vectors& v) { N_VScale(c, v[0], v[1]); return 0.0; });
        check("scale in place", [&](const Vectors& v) { N_VScale(c, v[0], v[0]); return 0.0; });
        check("const", [&](const Vectors& v) { N_VConst(c, v[0]); return 0.0; });
        check("add const", [&](const Vectors& v) { N_VAddConst(v[0], c, v[1]); return 0.0; });
        check("compare", [&](const Vectors& v) { N_VCompare(std::abs(c), v[0], v[1]); return 0.0; });
    }
    check("prod", [](const Vectors& v) { N_VProd(v[0], v[1], v[2]); return 0.0; });
    check("div", [](const Vectors& v) { N_VDiv(v[0], v[3], v[2]); return 0.0; });  // zeros give inf/nan alike
    check("abs", [](const Vectors& v) { N_VAbs(v[0], v[1]); return 0.0; });
    check("inv", [](const Vectors& v) { N_VInv(v[0], v[1]); return 0.0; });
    check("inv test", [](const Vectors& v) { return double(N_VInvTest(v[0], v[1])); });
    check("constraint mask", [](const Vectors& v) {
        const sunindextype n = NV_LENGTH_S(v[0]);
        for (sunindextype j = 0; j < n; ++j) NV_Ith_S(v[2], j) = double(int(j % 5) - 2);  // -2..2: every constraint
        return double(N_VConstrMask(v[2], v[0], v[1]));
    });
}

TEST_P(SerialVectorOps, Reductions) {
    check("dot", [](const Vectors& v) { return N_VDotProd(v[0], v[1]); });
    check("max norm", [](const Vectors& v) { return N_VMaxNorm(v[0]); });
    check("wrms norm", [](const Vectors& v) { return N_VWrmsNorm(v[0], v[1]); });
    check("wrms norm mask", [](const Vectors& v) { return N_VWrmsNormMask(v[0], v[1], v[2]); });
    check("min", [](const Vectors& v) { return N_VMin(v[0]); });
    check("wl2 norm", [](const Vectors& v) { return N_VWL2Norm(v[0], v[1]); });
    check("l1 norm", [](const Vectors& v) { return N_VL1Norm(v[0]); });
    check("min quotient", [](const Vectors& v) { return N_VMinQuotient(v[0], v[3]); });
    check("weighted square sum", [](const Vectors& v) { return N_VWSqrSumLocal(v[0], v[1]); });
    check("weighted square sum mask", [](const Vectors& v) { return N_VWSqrSumMaskLocal(v[0], v[1], v[2]); });
}

TEST_P(SerialVectorOps, FusedAndArrayOperationsMatchTheFallbacks) {
    for (double c0 : kCoefficients) {
        double c[5] = {c0, -1.0, 1.0, 0.7, -2.5};
        check("linear combination", [&](const Vectors& v) {
            N_Vector X[4] = {v[1], v[2], v[3], v[4]};
            return double(N_VLinearCombination(4, c, X, v[0]));
        }, 5);
        check("linear combination into X[0]", [&](const Vectors& v) {
            N_Vector X[4] = {v[0], v[2], v[3], v[4]};
            return double(N_VLinearCombination(4, c, X, v[0]));
        }, 5);
        check("scale add multi", [&](const Vectors& v) {
            N_Vector Y[3] = {v[1], v[2], v[3]}, Z[3] = {v[1], v[4], v[5]};  // in place and not
            return double(N_VScaleAddMulti(3, c, v[0], Y, Z));
        }, 6);
        check("dot multi", [&](const Vectors& v) {
            N_Vector Y[3] = {v[1], v[2], v[3]};
            double d[3];
            N_VDotProdMulti(3, v[0], Y, d);
            return d[0] + 2.0 * d[1] + 4.0 * d[2];
        });
        check("scale array", [&](const Vectors& v) {
            N_Vector X[2] = {v[0], v[1]}, Z[2] = {v[2], v[1]};
            return double(N_VScaleVectorArray(2, c, X, Z));
        });
        for (double b : kCoefficients)
            check("linear sum array", [&](const Vectors& v) {
                N_Vector X[2] = {v[0], v[1]}, Y[2] = {v[2], v[3]}, Z[2] = {v[4], v[3]};
                return double(N_VLinearSumVectorArray(2, c0, X, b, Y, Z));
            }, 5);
        check("const array", [&](const Vectors& v) {
            N_Vector Z[2] = {v[0], v[1]};
            return double(N_VConstVectorArray(2, c0, Z));
        });
    }
    check("wrms norm array", [](const Vectors& v) {
        N_Vector X[2] = {v[0], v[1]}, W[2] = {v[2], v[3]};
        double r[2];
        N_VWrmsNormVectorArray(2, X, W, r);
        return r[0] - r[1];
    });
    check("wrms norm mask array", [](const Vectors& v) {
        N_Vector X[2] = {v[0], v[1]}, W[2] = {v[2], v[2]};
        double r[2];
        N_VWrmsNormMaskVectorArray(2, X, W, v[3], r);
        return r[0] - r[1];
    });
    double a[2] = {0.3, -1.0};
    check("scale add multi array", [&](const Vectors& v) {
        N_Vector X[2] = {v[0], v[1]}, Y0[2] = {v[2], v[3]}, Y1[2] = {v[4], v[5]};
        N_Vector* Y[2] = {Y0, Y1};
        return double(N_VScaleAddMultiVectorArray(2, 2, a, X, Y, Y));
    }, 6);
    check("linear combination array", [&](const Vectors& v) {
        N_Vector X0[2] = {v[0], v[1]}, X1[2] = {v[2], v[3]}, Z[2] = {v[4], v[5]};
        N_Vector* X[2] = {X0, X1};
        return double(N_VLinearCombinationVectorArray(2, 2, a, X, Z));
    }, 6);
}

TEST_P(SerialVectorOps, ClonesKeepTheOperations) {
    const sunindextype n = GetParam();
    Vectors ours(c.ctx, 1, n, true, 3);
    N_Vector clone = N_VClone(ours[0]);
    EXPECT_EQ(clone->ops->nvlinearsum, ours[0]->ops->nvlinearsum);
    EXPECT_NE(clone->ops->nvlinearcombination, nullptr);
    EXPECT_EQ(N_VGetVectorID(clone), SUNDIALS_NVEC_SERIAL);  // the dense solver accepts it
    N_VDestroy(clone);
}

INSTANTIATE_TEST_SUITE_P(Lengths, SerialVectorOps, ::testing::Values(1, 4, 6, 13, 37));

}  // namespace
