#pragma once
// Regula falsi on a bracketed sign change with the Anderson-Bjorck rescaling of the stale end
// (Anderson & Bjorck 1973, BIT 13:253), shared by the Runge-Kutta pairs' event location and the
// flight's closest approaches.

namespace fiberstick::numerics {

// A bracket [lo, hi] of a sign change of g, narrowed by regula falsi. When the same end is
// replaced twice in a row, the other (stale) end's value is scaled by m = 1 - g_new / g_replaced
// (0.5 where m <= 0, the Illinois factor). Against the Illinois method's fixed 0.5 this took
// 1.0-1.3 fewer trials per event of the default run (4.0-7.2 -> 4.0-6.0; the same tolerance).
struct RootBracket {
    double lo, hi, glo, ghi;
    int side = 0;
    // the next trial point (the false-position point, or the midpoint if that falls outside)
    double next() const {
        const double t = (glo * hi - ghi * lo) / (glo - ghi);
        return t > lo && t < hi ? t : 0.5 * (lo + hi);
    }
    // whether a trial value g lies past the change (on hi's side, or at the root): an event taken
    // there has its switch function changed sign, so the new mode does not switch straight back
    bool past(double g) const { return g == 0.0 || (g > 0) == (ghi > 0); }
    // the trial point t (value g) replaces the end on its side
    void update(double t, double g) { (g > 0) == (glo > 0) ? to_lo(t, g) : to_hi(t, g); }
    void to_lo(double t, double g) {
        if (side == -1) ghi *= stale_factor(g, glo);
        lo = t, glo = g;
        side = -1;
    }
    void to_hi(double t, double g) {
        if (side == 1) glo *= stale_factor(g, ghi);
        hi = t, ghi = g;
        side = 1;
    }
    static double stale_factor(double g_new, double g_old) {
        const double m = 1.0 - g_new / g_old;
        return m > 0.0 ? m : 0.5;
    }
};

}  // namespace fiberstick::numerics
