#include "numerics/serial_vector_ops.hpp"

#include <nvector/nvector_serial.h>

#include <cfloat>
#include <cmath>

// Each operation follows the case analysis of SUNDIALS 6.4's nvector_serial.c (and, for the fused
// and vector-array operations, the fallback loops of sundials_nvector.c that CVODE ran before),
// so every floating-point operation is the one the library performs: z = c(x + y) when a == b is
// not rounded like a x + b y, and the special cases are kept for that reason, not for speed.
namespace fiberstick::sundials::detail {
namespace {

using Index = sunindextype;
inline Index len(N_Vector v) { return NV_LENGTH_S(v); }
inline double* dat(N_Vector v) { return NV_DATA_S(v); }

// f(i) for i = 0 .. n-1 in order; the state sizes of the flight (4, 6) get loops of constant trip
// count, which the compiler unrolls (the calls are made ~30 times per CVODE step).
template <class F>
inline void each(Index n, F&& f) {
    switch (n) {
        case 4: for (Index i = 0; i < 4; ++i) f(i); return;
        case 6: for (Index i = 0; i < 6; ++i) f(i); return;
        default: for (Index i = 0; i < n; ++i) f(i);
    }
}

void axpy(double a, N_Vector x, N_Vector y) {  // y <- a x + y
    const Index n = len(x);
    const double* xd = dat(x);
    double* yd = dat(y);
    if (a == 1.0) {
        each(n, [&](Index i) { yd[i] += xd[i]; });
    } else if (a == -1.0) {
        each(n, [&](Index i) { yd[i] -= xd[i]; });
    } else {
        each(n, [&](Index i) { yd[i] += a * xd[i]; });
    }
}

void linear_sum(double a, N_Vector x, double b, N_Vector y, N_Vector z) {
    if (b == 1.0 && z == y) return axpy(a, x, y);
    if (a == 1.0 && z == x) return axpy(b, y, x);
    const Index n = len(x);
    const double *xd = dat(x), *yd = dat(y);
    double* zd = dat(z);
    if (a == 1.0 && b == 1.0) {
        each(n, [&](Index i) { zd[i] = xd[i] + yd[i]; });
    } else if (a == 1.0 && b == -1.0) {
        each(n, [&](Index i) { zd[i] = xd[i] - yd[i]; });
    } else if (a == -1.0 && b == 1.0) {
        each(n, [&](Index i) { zd[i] = yd[i] - xd[i]; });
    } else if (a == 1.0) {
        each(n, [&](Index i) { zd[i] = (b * yd[i]) + xd[i]; });
    } else if (b == 1.0) {
        each(n, [&](Index i) { zd[i] = (a * xd[i]) + yd[i]; });
    } else if (a == -1.0) {
        each(n, [&](Index i) { zd[i] = (b * yd[i]) - xd[i]; });
    } else if (b == -1.0) {
        each(n, [&](Index i) { zd[i] = (a * xd[i]) - yd[i]; });
    } else if (a == b) {
        each(n, [&](Index i) { zd[i] = a * (xd[i] + yd[i]); });
    } else if (a == -b) {
        each(n, [&](Index i) { zd[i] = a * (xd[i] - yd[i]); });
    } else {
        each(n, [&](Index i) { zd[i] = (a * xd[i]) + (b * yd[i]); });
    }
}

void constant(double c, N_Vector z) {
    const Index n = len(z);
    double* zd = dat(z);
    each(n, [&](Index i) { zd[i] = c; });
}

void prod(N_Vector x, N_Vector y, N_Vector z) {
    const Index n = len(x);
    const double *xd = dat(x), *yd = dat(y);
    double* zd = dat(z);
    each(n, [&](Index i) { zd[i] = xd[i] * yd[i]; });
}

void div(N_Vector x, N_Vector y, N_Vector z) {
    const Index n = len(x);
    const double *xd = dat(x), *yd = dat(y);
    double* zd = dat(z);
    each(n, [&](Index i) { zd[i] = xd[i] / yd[i]; });
}

void scale(double c, N_Vector x, N_Vector z) {
    const Index n = len(x);
    const double* xd = dat(x);
    double* zd = dat(z);
    if (z == x) {
        each(n, [&](Index i) { zd[i] *= c; });
    } else if (c == 1.0) {
        each(n, [&](Index i) { zd[i] = xd[i]; });
    } else if (c == -1.0) {
        each(n, [&](Index i) { zd[i] = -xd[i]; });
    } else {
        each(n, [&](Index i) { zd[i] = c * xd[i]; });
    }
}

void abs_value(N_Vector x, N_Vector z) {
    const Index n = len(x);
    const double* xd = dat(x);
    double* zd = dat(z);
    each(n, [&](Index i) { zd[i] = std::fabs(xd[i]); });
}

void inv(N_Vector x, N_Vector z) {
    const Index n = len(x);
    const double* xd = dat(x);
    double* zd = dat(z);
    each(n, [&](Index i) { zd[i] = 1.0 / xd[i]; });
}

void add_const(N_Vector x, double b, N_Vector z) {
    const Index n = len(x);
    const double* xd = dat(x);
    double* zd = dat(z);
    each(n, [&](Index i) { zd[i] = xd[i] + b; });
}

double dot(N_Vector x, N_Vector y) {
    const Index n = len(x);
    const double *xd = dat(x), *yd = dat(y);
    double sum = 0.0;
    each(n, [&](Index i) { sum += xd[i] * yd[i]; });
    return sum;
}

double max_norm(N_Vector x) {
    const Index n = len(x);
    const double* xd = dat(x);
    double m = 0.0;
    for (Index i = 0; i < n; ++i)
        if (std::fabs(xd[i]) > m) m = std::fabs(xd[i]);
    return m;
}

double weighted_square_sum(N_Vector x, N_Vector w) {
    const Index n = len(x);
    const double *xd = dat(x), *wd = dat(w);
    double sum = 0.0;
    each(n, [&](Index i) {
        const double p = xd[i] * wd[i];
        sum += p * p;
    });
    return sum;
}

double weighted_square_sum_mask(N_Vector x, N_Vector w, N_Vector id) {
    const Index n = len(x);
    const double *xd = dat(x), *wd = dat(w), *idd = dat(id);
    double sum = 0.0;
    for (Index i = 0; i < n; ++i) {
        if (idd[i] > 0.0) {
            const double p = xd[i] * wd[i];
            sum += p * p;
        }
    }
    return sum;
}

double wrms_norm(N_Vector x, N_Vector w) { return std::sqrt(weighted_square_sum(x, w) / len(x)); }
double wrms_norm_mask(N_Vector x, N_Vector w, N_Vector id) {
    return std::sqrt(weighted_square_sum_mask(x, w, id) / len(x));
}

double min_value(N_Vector x) {
    const Index n = len(x);
    const double* xd = dat(x);
    double m = xd[0];
    for (Index i = 1; i < n; ++i)
        if (xd[i] < m) m = xd[i];
    return m;
}

double wl2_norm(N_Vector x, N_Vector w) { return std::sqrt(weighted_square_sum(x, w)); }

double l1_norm(N_Vector x) {
    const Index n = len(x);
    const double* xd = dat(x);
    double sum = 0.0;
    each(n, [&](Index i) { sum += std::fabs(xd[i]); });
    return sum;
}

void compare(double c, N_Vector x, N_Vector z) {
    const Index n = len(x);
    const double* xd = dat(x);
    double* zd = dat(z);
    each(n, [&](Index i) { zd[i] = std::fabs(xd[i]) >= c ? 1.0 : 0.0; });
}

booleantype inv_test(N_Vector x, N_Vector z) {
    const Index n = len(x);
    const double* xd = dat(x);
    double* zd = dat(z);
    booleantype no_zero = SUNTRUE;
    for (Index i = 0; i < n; ++i) {
        if (xd[i] == 0.0) no_zero = SUNFALSE;
        else zd[i] = 1.0 / xd[i];
    }
    return no_zero;
}

booleantype constraint_mask(N_Vector c, N_Vector x, N_Vector m) {
    const Index n = len(x);
    const double *cd = dat(c), *xd = dat(x);
    double* md = dat(m);
    bool violated = false;
    for (Index i = 0; i < n; ++i) {
        md[i] = 0.0;
        if (cd[i] == 0.0) continue;
        if ((std::fabs(cd[i]) > 1.5 && xd[i] * cd[i] <= 0.0) || (std::fabs(cd[i]) > 0.5 && xd[i] * cd[i] < 0.0)) {
            md[i] = 1.0;
            violated = true;
        }
    }
    return violated ? SUNFALSE : SUNTRUE;
}

double min_quotient(N_Vector num, N_Vector denom) {
    const Index n = len(num);
    const double *nd = dat(num), *dd = dat(denom);
    bool first = true;
    double m = DBL_MAX;
    for (Index i = 0; i < n; ++i) {
        if (dd[i] == 0.0) continue;
        const double q = nd[i] / dd[i];
        if (first) m = q, first = false;
        else m = m < q ? m : q;
    }
    return m;
}

// ---- fused and vector-array operations: the generic fallbacks' sequence of single operations
int linear_combination(int nvec, double* c, N_Vector* X, N_Vector z) {
    scale(c[0], X[0], z);
    for (int i = 1; i < nvec; ++i) axpy(c[i], X[i], z);  // linear_sum(c_i, X_i, 1, z, z)
    return 0;
}

int scale_add_multi(int nvec, double* a, N_Vector x, N_Vector* Y, N_Vector* Z) {
    for (int i = 0; i < nvec; ++i) linear_sum(a[i], x, 1.0, Y[i], Z[i]);
    return 0;
}

int dot_multi(int nvec, N_Vector x, N_Vector* Y, double* dots) {
    for (int i = 0; i < nvec; ++i) dots[i] = dot(x, Y[i]);
    return 0;
}

int linear_sum_array(int nvec, double a, N_Vector* X, double b, N_Vector* Y, N_Vector* Z) {
    for (int i = 0; i < nvec; ++i) linear_sum(a, X[i], b, Y[i], Z[i]);
    return 0;
}

int scale_array(int nvec, double* c, N_Vector* X, N_Vector* Z) {
    for (int i = 0; i < nvec; ++i) scale(c[i], X[i], Z[i]);
    return 0;
}

int const_array(int nvec, double c, N_Vector* Z) {
    for (int i = 0; i < nvec; ++i) constant(c, Z[i]);
    return 0;
}

int wrms_norm_array(int nvec, N_Vector* X, N_Vector* W, double* norms) {
    for (int i = 0; i < nvec; ++i) norms[i] = wrms_norm(X[i], W[i]);
    return 0;
}

int wrms_norm_mask_array(int nvec, N_Vector* X, N_Vector* W, N_Vector id, double* norms) {
    for (int i = 0; i < nvec; ++i) norms[i] = wrms_norm_mask(X[i], W[i], id);
    return 0;
}

int scale_add_multi_array(int nvec, int nsum, double* a, N_Vector* X, N_Vector** Y, N_Vector** Z) {
    for (int i = 0; i < nvec; ++i)
        for (int j = 0; j < nsum; ++j) linear_sum(a[j], X[i], 1.0, Y[j][i], Z[j][i]);
    return 0;
}

int linear_combination_array(int nvec, int nsum, double* c, N_Vector** X, N_Vector* Z) {
    for (int i = 0; i < nvec; ++i) {
        scale(c[0], X[0][i], Z[i]);
        for (int j = 1; j < nsum; ++j) axpy(c[j], X[j][i], Z[i]);
    }
    return 0;
}

}  // namespace

void install_serial_ops(N_Vector v) noexcept {
    N_Vector_Ops o = v->ops;
    o->nvlinearsum = linear_sum;
    o->nvconst = constant;
    o->nvprod = prod;
    o->nvdiv = div;
    o->nvscale = scale;
    o->nvabs = abs_value;
    o->nvinv = inv;
    o->nvaddconst = add_const;
    o->nvdotprod = dot;
    o->nvmaxnorm = max_norm;
    o->nvwrmsnorm = wrms_norm;
    o->nvwrmsnormmask = wrms_norm_mask;
    o->nvmin = min_value;
    o->nvwl2norm = wl2_norm;
    o->nvl1norm = l1_norm;
    o->nvcompare = compare;
    o->nvinvtest = inv_test;
    o->nvconstrmask = constraint_mask;
    o->nvminquotient = min_quotient;

    o->nvlinearcombination = linear_combination;
    o->nvscaleaddmulti = scale_add_multi;
    o->nvdotprodmulti = dot_multi;
    o->nvlinearsumvectorarray = linear_sum_array;
    o->nvscalevectorarray = scale_array;
    o->nvconstvectorarray = const_array;
    o->nvwrmsnormvectorarray = wrms_norm_array;
    o->nvwrmsnormmaskvectorarray = wrms_norm_mask_array;
    o->nvscaleaddmultivectorarray = scale_add_multi_array;
    o->nvlinearcombinationvectorarray = linear_combination_array;

    o->nvdotprodlocal = dot;
    o->nvmaxnormlocal = max_norm;
    o->nvminlocal = min_value;
    o->nvl1normlocal = l1_norm;
    o->nvinvtestlocal = inv_test;
    o->nvconstrmasklocal = constraint_mask;
    o->nvminquotientlocal = min_quotient;
    o->nvwsqrsumlocal = weighted_square_sum;
    o->nvwsqrsummasklocal = weighted_square_sum_mask;
    o->nvdotprodmultilocal = dot_multi;
}

}  // namespace fiberstick::sundials::detail
