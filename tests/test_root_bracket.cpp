// The bracketed regula falsi (src/numerics/root_bracket.hpp) on functions with known roots:
// it converges to the root, ends past the sign change, and the Anderson-Bjorck rescaling needs no
// more trials than the Illinois method's fixed halving on smooth convex and concave cases.
#include "numerics/root_bracket.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>

using fiberstick::numerics::RootBracket;

namespace {
struct Found {
    double t;
    int trials;
};
// Narrows [lo, hi] until |g| <= tol at a point past the change (as the event searches do).
Found solve(const std::function<double(double)>& g, double lo, double hi, double tol, bool illinois = false) {
    RootBracket b{lo, hi, g(lo), g(hi)};
    for (int k = 1; k <= 200; ++k) {
        const double t = b.next();
        const double v = g(t);
        if (std::abs(v) <= tol && b.past(v)) return {t, k};
        if (illinois) {  // the fixed factor 0.5, for comparison
            const bool lo_side = (v > 0) == (b.glo > 0);
            if (lo_side && b.side == -1) b.ghi *= 0.5;
            if (!lo_side && b.side == 1) b.glo *= 0.5;
            if (lo_side) b.lo = t, b.glo = v, b.side = -1;
            else b.hi = t, b.ghi = v, b.side = 1;
            continue;
        }
        b.update(t, v);
    }
    return {b.hi, 201};
}
}  // namespace

TEST(RootBracket, ConvergesPastTheChangeWithFewerTrialsThanIllinois) {
    struct Case {
        const char* name;
        std::function<double(double)> g;
        double lo, hi, root;
    };
    const Case cases[] = {
        {"exp(t) - 2", [](double t) { return std::exp(t) - 2.0; }, 0.0, 1.0, std::log(2.0)},
        {"cos(t) - t", [](double t) { return std::cos(t) - t; }, 0.0, 1.0, 0.7390851332151607},
        {"t^5 - 0.3 (flat start)", [](double t) { return std::pow(t, 5) - 0.3; }, 0.0, 1.0, std::pow(0.3, 0.2)},
        {"1 - 1/(20 t) (steep start)", [](double t) { return 1.0 - 1.0 / (20.0 * t); }, 1e-3, 1.0, 0.05},
        {"decreasing: 0.2 - t^3", [](double t) { return 0.2 - t * t * t; }, 0.0, 1.0, std::cbrt(0.2)},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        const double tol = 1e-12;
        const Found ab = solve(c.g, c.lo, c.hi, tol), il = solve(c.g, c.lo, c.hi, tol, true);
        EXPECT_LE(ab.trials, 40);
        EXPECT_NEAR(ab.t, c.root, 1e-9);
        // past the change: g at the result has the sign g has at hi (or is zero)
        const double v = c.g(ab.t), g_hi = c.g(c.hi);
        EXPECT_TRUE(v == 0.0 || (v > 0) == (g_hi > 0));
        EXPECT_LE(ab.trials, il.trials);
        std::printf("[root] %-28s Anderson-Bjorck %2d trials, Illinois %2d\n", c.name, ab.trials, il.trials);
    }
}
