#pragma once
// Normal contact laws in normalised variables (contact.md sections 2 and 5).
//
// A normal impact is integrated in a "shape" variable q of the contact radius (q = sqrt(a/a0)
// for JKR, q = delta^(1/4) ~ sqrt(a) for Hertz) rather than in the overlap: the JKR curve delta(a) has a fold at rupture (d delta / d a = 0), where the force as a
// function of overlap has a square-root singularity. As functions of q, the overlap, force and
// dashpot factor are smooth (polynomials in sqrt(q)), and with the time change dt/ds = d delta/dq
// the equations of motion
//     dq/ds = p,  dp/ds = g(q) (-F(q) - alpha c(q) p),  dt/ds = g(q),  g = d delta / d q
// are polynomial, smooth through the fold and through first touch. p = d delta / dt is the
// normal velocity.
#include <cmath>

namespace fiberstick::jkr {

// 6^(1/3), the constant of the Chokshi normalisation.
inline constexpr double cbrt6 = 1.8171205928321397;
// Key points on the JKR curve, x = a/a0 (contact.md section 2).
inline constexpr double x_fold = 1.0 / (cbrt6 * cbrt6);   // 6^(-2/3): separation, delta = -delta_C
inline constexpr double x_max_tension = 0.6299605249474366;  // 2^(-2/3): F = -F_C
inline constexpr double x_first_touch = 0.7631428283688879;  // (2/3)^(2/3): contact forms at delta = 0

// delta/delta_C = 6^(1/3) (2 x^2 - 4/3 x^(1/2))   (Chokshi et al. 1993; Marshall 2009)
inline double overlap(double x) { return cbrt6 * (2.0 * x * x - (4.0 / 3.0) * std::sqrt(x)); }
// F_ne/F_C = 4 x^3 - 4 x^(3/2)
inline double force(double x) { return 4.0 * x * x * x - 4.0 * x * std::sqrt(x); }
// d(delta/delta_C)/dx
inline double overlap_slope(double x) { return cbrt6 * (4.0 * x - (2.0 / 3.0) / std::sqrt(x)); }
// Energy along the equilibrium curve, int F d delta from x = 0 (no contact, delta = 0), in F_C delta_C.
// Closed-form antiderivative of F(x) overlap_slope(x).
inline double curve_energy(double x) {
    const double s = std::sqrt(x);
    const double x2 = x * x;
    return cbrt6 * ((16.0 / 5.0) * x2 * x2 * x - (16.0 / 3.0) * x2 * x * s + (4.0 / 3.0) * x2);
}

// Contact radius x = a/a0 on the stable branch for a normalised overlap delta/delta_C >= -1.
// Closed form via the resolvent cubic of y^4 - (2/3) y - delta/(2 6^(1/3)) = 0 (y = sqrt x),
// written without cancellation, then polished by Newton (monotone from the right on the
// stable branch). Below -1 (rounding) it clamps to the fold.
double contact_radius(double overlap_hat);

}  // namespace fiberstick::jkr

namespace fiberstick::impact {

// Values of one law at a point q, for the right-hand side (and its Jacobian).
struct LawPoint {
    double g;   // d delta / d q
    double F;   // normal elastic(-adhesive) force
    double c;   // dashpot factor (damping force = -alpha c p)
};
struct LawSlopes {
    double dg, dF, dc;  // derivatives with respect to q
};

// JKR in Chokshi units (length delta_C, force F_C, time t* = sqrt(m delta_C / F_C)) with
// q = sqrt(a/a0): then delta, F, the dashpot factor and the energy are polynomials in q (no
// square root or division in the right-hand side):
//   delta = 6^(1/3) (2 q^4 - 4/3 q),  F = 4 q^6 - 4 q^3,  c = sqrt(2/6^(1/3)) q.
struct JkrLaw {
    static constexpr double c0 = 1.0491150634216482;  // sqrt(2 / 6^(1/3)); tested against the dimensional k_N
    static double from_radius(double x) { return std::sqrt(x); }
    static LawPoint at(double q) {
        const double q3 = q * q * q;
        return {jkr::cbrt6 * (8.0 * q3 - 4.0 / 3.0), 4.0 * q3 * (q3 - 1.0), c0 * q};
    }
    static LawSlopes slopes(double q) {
        const double q2 = q * q;
        return {jkr::cbrt6 * 24.0 * q2, q2 * (24.0 * q2 * q - 12.0), c0};
    }
    static double overlap(double q) { return jkr::cbrt6 * (2.0 * q * q * q * q - (4.0 / 3.0) * q); }
    static double energy(double q) {
        const double q2 = q * q, q4 = q2 * q2;
        return jkr::cbrt6 * q4 * ((16.0 / 5.0) * q4 * q2 - (16.0 / 3.0) * q2 * q + 4.0 / 3.0);
    }
};

// Hertz in impact units (length L = (m v^2 / K)^(2/5) with K = 4/3 E sqrt(R), velocity v), so
// that delta'' = -delta^(3/2) - alpha delta^(1/4) delta' with unit approach speed.
// q = delta^(1/4) makes everything polynomial: delta = q^4, F = q^6, c = q.
struct HertzLaw {
    static double from_radius(double) { return 0.0; }
    static LawPoint at(double q) {
        const double q2 = q * q;
        return {4.0 * q2 * q, q2 * q2 * q2, q};
    }
    static LawSlopes slopes(double q) {
        const double q2 = q * q;
        return {12.0 * q2, 6.0 * q2 * q2 * q, 1.0};
    }
    static double overlap(double q) { const double q2 = q * q; return q2 * q2; }
    static double energy(double q) { const double q2 = q * q; return 0.4 * q2 * q2 * q2 * q2 * q2; }
};

}  // namespace fiberstick::impact
