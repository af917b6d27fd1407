#pragma once
// The Illinois method (regula falsi with the stale end's value halved) on a bracketed sign
// change, shared by the Runge-Kutta pairs' event location and the flight's closest approaches.

namespace fiberstick::numerics {

// A bracket [lo, hi] of a sign change of g, narrowed by the Illinois method (regula falsi with
// the stale end's value halved).
struct IllinoisBracket {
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
        lo = t, glo = g;
        if (side == -1) ghi *= 0.5;
        side = -1;
    }
    void to_hi(double t, double g) {
        hi = t, ghi = g;
        if (side == 1) glo *= 0.5;
        side = 1;
    }
};

}  // namespace fiberstick::numerics
