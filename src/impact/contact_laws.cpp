#include "impact/contact_laws.hpp"

#include <algorithm>

namespace fiberstick::jkr {

double contact_radius(double overlap_hat) {
    if (overlap_hat <= -1.0) return x_fold;
    // y^4 - (2/3) y - c = 0 with y = sqrt(x), c = delta_hat / (2 6^(1/3)). Ferrari: with m > 0 the
    // root of the resolvent cubic m^3 + c m - 1/18 = 0, (y^2 + m)^2 = 2m (y + 1/(6m))^2 and the
    // stable-branch root is the larger root of y^2 - sqrt(2m) y + m - sqrt(2m)/(6m) = 0.
    const double c = overlap_hat / (2.0 * cbrt6);
    // Cardano with u^3 = 1/36 + sqrt(1/1296 + c^3/27), v = -c/(3u); one real root for c > c_fold.
    const double disc = std::max(0.0, 1.0 / 1296.0 + c * c * c / 27.0);
    const double u = std::cbrt(1.0 / 36.0 + std::sqrt(disc));
    const double v = -c / (3.0 * u);
    // u + v cancels for large c > 0: use u + v = (u^3 + v^3) / (u^2 - uv + v^2), u^3 + v^3 = 1/18.
    const double m = c > 0.0 ? (1.0 / 18.0) / (u * u - u * v + v * v) : u + v;
    const double r2m = std::sqrt(2.0 * m);
    const double y = 0.5 * (r2m + std::sqrt(std::max(0.0, 2.0 * r2m / (6.0 * m) * 2.0 - 2.0 * m)));
    double x = std::max(y * y, x_fold);
    // Newton polish on delta(x) = overlap_hat; skipped at the fold where the slope vanishes.
    for (int k = 0; k < 3; ++k) {
        const double slope = overlap_slope(x);
        if (slope <= 1e-8) break;
        const double dx = (overlap(x) - overlap_hat) / slope;
        x = std::max(x - dx, x_fold);
        if (std::abs(dx) <= 1e-16 * x) break;
    }
    return x;
}

}  // namespace fiberstick::jkr
