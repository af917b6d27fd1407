#pragma once
// Dormand-Prince 8(5,3) explicit Runge-Kutta with step control and its 7th-order dense output
// (Hairer, Norsett & Wanner, Solving ODEs I, 2nd ed., sec. II.5 and II.6, code DOP853; the pair
// of Prince & Dormand 1981). Same interface as Dopri5 (dopri5.hpp), for tight tolerances on
// smooth systems, where its 12 evaluations per step buy far longer steps than Dopri5's 6.
//
// Events: the sign change is located on the dense output (3 more evaluations, once per step
// that has an event); the state there comes from full steps of the located length from the
// start of the step (for a level crossing, Newton on that length), as Dopri5's event location,
// or (EventState::dense_output) from the 7th-order dense output itself, one evaluation instead
// of 12 or 13.
#include "numerics/rk_core.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>

namespace fiberstick::numerics {

namespace dop853 {
// The method's coefficients (DOP853, Hairer's published table).
inline constexpr double a21 = 5.26001519587677318785587544488e-02;
inline constexpr double a31 = 1.97250569845378994544595329183e-02, a32 = 5.91751709536136983633785987549e-02;
inline constexpr double a41 = 2.95875854768068491816892993775e-02, a43 = 8.87627564304205475450678981324e-02;
inline constexpr double a51 = 2.41365134159266685502369798665e-01, a53 = -8.84549479328286085344864962717e-01,
                        a54 = 9.24834003261792003115737966543e-01;
inline constexpr double a61 = 3.7037037037037037037037037037e-02, a64 = 1.70828608729473871279604482173e-01,
                        a65 = 1.25467687566822425016691814123e-01;
inline constexpr double a71 = 3.7109375e-02, a74 = 1.70252211019544039314978060272e-01,
                        a75 = 6.02165389804559606850219397283e-02, a76 = -1.7578125e-02;
inline constexpr double a81 = 3.70920001185047927108779319836e-02, a84 = 1.70383925712239993810214054705e-01,
                        a85 = 1.07262030446373284651809199168e-01, a86 = -1.53194377486244017527936158236e-02,
                        a87 = 8.27378916381402288758473766002e-03;
inline constexpr double a91 = 6.24110958716075717114429577812e-01, a94 = -3.36089262944694129406857109825,
                        a95 = -8.68219346841726006818189891453e-01, a96 = 2.75920996994467083049415600797e+01,
                        a97 = 2.01540675504778934086186788979e+01, a98 = -4.34898841810699588477366255144e+01;
inline constexpr double a101 = 4.77662536438264365890433908527e-01, a104 = -2.48811461997166764192642586468,
                        a105 = -5.90290826836842996371446475743e-01, a106 = 2.12300514481811942347288949897e+01,
                        a107 = 1.52792336328824235832596922938e+01, a108 = -3.32882109689848629194453265587e+01,
                        a109 = -2.03312017085086261358222928593e-02;
inline constexpr double a111 = -9.3714243008598732571704021658e-01, a114 = 5.18637242884406370830023853209,
                        a115 = 1.09143734899672957818500254654, a116 = -8.14978701074692612513997267357,
                        a117 = -1.85200656599969598641566180701e+01, a118 = 2.27394870993505042818970056734e+01,
                        a119 = 2.49360555267965238987089396762, a1110 = -3.0467644718982195003823669022;
inline constexpr double a121 = 2.27331014751653820792359768449, a124 = -1.05344954667372501984066689879e+01,
                        a125 = -2.00087205822486249909675718444, a126 = -1.79589318631187989172765950534e+01,
                        a127 = 2.79488845294199600508499808837e+01, a128 = -2.85899827713502369474065508674,
                        a129 = -8.87285693353062954433549289258, a1210 = 1.23605671757943030647266201528e+01,
                        a1211 = 6.43392746015763530355970484046e-01;
inline constexpr double b1 = 5.42937341165687622380535766363e-02, b6 = 4.45031289275240888144113950566,
                        b7 = 1.89151789931450038304281599044, b8 = -5.8012039600105847814672114227,
                        b9 = 3.1116436695781989440891606237e-01, b10 = -1.52160949662516078556178806805e-01,
                        b11 = 2.01365400804030348374776537501e-01, b12 = 4.47106157277725905176885569043e-02;
// 3rd-order embedded weights and the 5th-order error coefficients
inline constexpr double bhh1 = 0.244094488188976377952755905512, bhh2 = 0.733846688281611857341361741547,
                        bhh3 = 0.220588235294117647058823529412e-01;
inline constexpr double er1 = 0.1312004499419488073250102996e-01, er6 = -0.1225156446376204440720569753e+01,
                        er7 = -0.4957589496572501915214079952, er8 = 0.1664377182454986536961530415e+01,
                        er9 = -0.3503288487499736816886487290, er10 = 0.3341791187130174790297318841,
                        er11 = 0.8192320648511571246570742613e-01, er12 = -0.2235530786388629525884427845e-01;
// the three extra stages of the dense output (k13 = f at the step's end)
inline constexpr double a141 = 5.61675022830479523392909219681e-02, a147 = 2.53500210216624811088794765333e-01,
                        a148 = -2.46239037470802489917441475441e-01, a149 = -1.24191423263816360469010140626e-01,
                        a1410 = 1.5329179827876569731206322685e-01, a1411 = 8.20105229563468988491666602057e-03,
                        a1412 = 7.56789766054569976138603589584e-03, a1413 = -8.298e-03;
inline constexpr double a151 = 3.18346481635021405060768473261e-02, a156 = 2.83009096723667755288322961402e-02,
                        a157 = 5.35419883074385676223797384372e-02, a158 = -5.49237485713909884646569340306e-02,
                        a1511 = -1.08347328697249322858509316994e-04, a1512 = 3.82571090835658412954920192323e-04,
                        a1513 = -3.40465008687404560802977114492e-04, a1514 = 1.41312443674632500278074618366e-01;
inline constexpr double a161 = -4.28896301583791923408573538692e-01, a166 = -4.69762141536116384314449447206,
                        a167 = 7.68342119606259904184240953878, a168 = 4.06898981839711007970213554331,
                        a169 = 3.56727187455281109270669543021e-01, a1613 = -1.39902416515901462129418009734e-03,
                        a1614 = 2.9475147891527723389556272149, a1615 = -9.15095847217987001081870187138;
// dense output: rows 4..7 over (k1, k6, k7, k8, k9, k10, k11, k12, k13, k14, k15, k16)
inline constexpr double d[4][12] = {
    {-0.84289382761090128651353491142e+01, 0.56671495351937776962531783590, -0.30689499459498916912797304727e+01,
     0.23846676565120698287728149680e+01, 0.21170345824450282767155149946e+01, -0.87139158377797299206789907490,
     0.22404374302607882758541771650e+01, 0.63157877876946881815570249290, -0.88990336451333310820698117400e-01,
     0.18148505520854727256656404962e+02, -0.91946323924783554000451984436e+01, -0.44360363875948939664310572000e+01},
    {0.10427508642579134603413151009e+02, 0.24228349177525818288430175319e+03, 0.16520045171727028198505394887e+03,
     -0.37454675472269020279518312152e+03, -0.22113666853125306036270938578e+02, 0.77334326684722638389603898808e+01,
     -0.30674084731089398182061213626e+02, -0.93321305264302278729567221706e+01, 0.15697238121770843886131091075e+02,
     -0.31139403219565177677282850411e+02, -0.93529243588444783865713862664e+01, 0.35816841486394083752465898540e+02},
    {0.19985053242002433820987653617e+02, -0.38703730874935176555105901742e+03, -0.18917813819516756882830838328e+03,
     0.52780815920542364900561016686e+03, -0.11573902539959630126141871134e+02, 0.68812326946963000169666922661e+01,
     -0.10006050966910838403183860980e+01, 0.77771377980534432092869265740, -0.27782057523535084065932004339e+01,
     -0.60196695231264120758267380846e+02, 0.84320405506677161018159903784e+02, 0.11992291136182789328035130030e+02},
    {-0.25693933462703749003312586129e+02, -0.15418974869023643374053993627e+03, -0.23152937917604549567536039109e+03,
     0.35763911791061412378285349910e+03, 0.93405324183624310003907691704e+02, -0.37458323136451633156875139351e+02,
     0.10409964950896230045147246184e+03, 0.29840293426660503123344363579e+02, -0.43533456590011143754432175058e+02,
     0.96324553959188282948394950600e+02, -0.39177261675615439165231486172e+02, -0.14972683625798562581422125276e+03}};
}  // namespace dop853

// Where a located event's state comes from: a full step of the located length from the step's
// start (8th order), or the dense output at the root (7th order, its error of the size of the
// step's own local error; one evaluation, for f there).
enum class EventState { full_step, dense_output };

template <int N, class Rhs>
class Dop853 : public RkCore<N, Rhs> {
    using Base = RkCore<N, Rhs>;
    using Base::set_, Base::s_, Base::h_, Base::last_rejected_, Base::y_, Base::f_, Base::s_prev_, Base::h_prev_,
        Base::y_prev_, Base::f_prev_, Base::stats_, Base::h_max_, Base::eval, Base::initial_step;

public:
    using Vec = typename Base::Vec;
    using Located = typename Base::Located;

    Dop853(Rhs rhs, const Dopri5Settings& settings) : Base(rhs, settings) {}

    void set_event_state(EventState e) { event_state_ = e; }

    void init(double s0, const Vec& y0) {
        restart(s0, y0, set_.initial_step);
        stats_ = {};
    }
    void restart(double s0, const Vec& y0, double step) {
        this->start_at(s0, y0, step);
        dense_ready_ = false;
    }

    // Takes one accepted step (retrying rejected attempts internally).
    StepStatus step() {
        if (stats_.steps >= set_.max_steps) return StepStatus::too_many_steps;
        h_ = std::min(h_, h_max_);
        for (;;) {
            if (this->step_too_small()) return StepStatus::step_underflow;
            Vec y1;
            stages(y_, f_, h_, y1);
            // Hairer's error estimate (5th order, corrected by the 3rd-order one) in DOP853's RMS
            // norm of the scaled errors. (Dopri5 uses the max norm. Here the RMS norm gives smaller
            // errors for fewer steps: bench oblique, max norm at rtol 1e-9: 2.4e-11 in 71.6 steps,
            // RMS at 1e-10: 1.1e-11 in 65.2; the max norm's rejections follow its worst component.)
            const Vec inv_sc = this->inverse_error_scales(y1);
            const Vec d5 = (dop853::er1 * f_ + dop853::er6 * k_[6] + dop853::er7 * k_[7] + dop853::er8 * k_[8] +
                            dop853::er9 * k_[9] + dop853::er10 * k_[10] + dop853::er11 * k_[11] + dop853::er12 * k_[12])
                               .cwiseProduct(inv_sc);
            const Vec d3 = (bk_ - dop853::bhh1 * f_ - dop853::bhh2 * k_[9] - dop853::bhh3 * k_[12]).cwiseProduct(inv_sc);
            const double e5 = std::sqrt(d5.squaredNorm() / N), e3 = std::sqrt(d3.squaredNorm() / N);
            const double deno = e5 * e5 + 0.01 * e3 * e3;
            double e = deno > 0.0 ? std::abs(h_) * e5 * e5 / std::sqrt(deno) : 0.0;
            if (!std::isfinite(e) || !std::isfinite(y1.sum())) {  // (a sum: cheaper than allFinite, inf or NaN alike)
                if (h_ > 0) {  // overflow in a too-long step: shrink and retry
                    h_ *= 0.1;
                    ++stats_.rejected;
                    continue;
                }
                return StepStatus::not_finite;
            }
            // Elementary controller h (safe / err)^(1/8), clamped to [1/3, 6] (DOP853's defaults).
            constexpr double safe = 0.9, fac_min = 1.0 / 3.0, fac_max = 6.0;
            const double fac = std::sqrt(std::sqrt(std::sqrt(std::max(e, 1e-300))));  // err^(1/8); pow() cost more
            if (e <= 1.0) {
                Vec f1;
                eval(y1, f1);  // k13: the next step's first stage
                this->accept(y1, f1, h_ * std::clamp(safe / fac, fac_min, fac_max));
                dense_ready_ = false;
                return StepStatus::ok;
            }
            this->reject(std::clamp(safe / fac, fac_min, 1.0));
        }
    }

    // Where component i crosses `level` within the last accepted step (the caller saw the sign
    // change); theta_hi < 1 restricts the search to the first part of the step. The state at the
    // dense output's root comes from a full step from the start of the step, then one Newton
    // correction of the step length (to first order in it), so it meets the level; or from the
    // dense output there, with component i set to the level.
    Located locate(int i, double level, double theta_hi = 1.0) {
        prepare_dense();
        auto g = [&](double th) { return dense_component(th, i) - level; };
        const double th = bracketed_root(g, 0.0, theta_hi, y_prev_[i] - level, g(theta_hi));
        const double h = th * h_prev_;
        Located out;
        if (event_state_ == EventState::dense_output) {
            dense_at(th, out);
            out.y[i] = level;
            eval(out.y, out.f);
            return out;
        }
        full_step(h, out);
        // one Newton correction of the length, applied to the state to first order: the dense
        // root is accurate to ~rtol, so the correction's square is far below rounding
        if (out.f[i] != 0.0 && std::isfinite(out.y[i])) {
            const double dh = -(out.y[i] - level) / out.f[i];
            out.s += dh;
            out.y += dh * out.f;
            out.y[i] = level;
            eval(out.y, out.f);
        }
        return out;
    }
    // A sign change of g(y, f) (or g(y), see event_value; then the dense output skips the
    // derivative) within the last accepted step (the caller saw it between y_prev() and y()),
    // located on the dense output (to a step-length bracket of 1e-14 or |g| <= g_tol, at least
    // event_root_tolerance); the state there comes from a full step of that length (g holds there
    // to the dense output's accuracy, 7th order), or from the dense output (EventState::dense_output).
    template <class G>
    Located locate_fn(G&& g, double g_tol = 0.0) {
        return locate_fn(g, event_value(g, y_prev_, f_prev_), event_value(g, y_, f_), g_tol);
    }
    // The same with g's values at the step's ends given (the caller's evaluations there).
    template <class G>
    Located locate_fn(G&& g, double glo, double ghi, double g_tol = 0.0) {
        if ((glo > 0) == (ghi > 0)) return Located{s_prev_, y_prev_, f_prev_};  // no sign change: the start
        const double th = dense_root(g, glo, ghi, g_tol);
        Located out;
        if (th >= 1.0) return Located{s_, y_, f_};
        if (event_state_ == EventState::dense_output) {
            dense_at(th, out);
            eval(out.y, out.f);
            return out;
        }
        full_step(th * h_prev_, out);
        return out;
    }
    // As locate_fn, for an event that switches nothing and only needs to know where it fell:
    // the state from the dense output, f not evaluated (left as the step's end f). No evaluations
    // beyond the dense output's three (once per step) and g's.
    template <class G>
    Located locate_fn_dense(G&& g, double g_tol = 0.0) {
        return locate_fn_dense(g, event_value(g, y_prev_, f_prev_), event_value(g, y_, f_), g_tol);
    }
    template <class G>
    Located locate_fn_dense(G&& g, double glo, double ghi, double g_tol = 0.0) {
        if ((glo > 0) == (ghi > 0)) return Located{s_prev_, y_prev_, f_prev_};
        const double th = dense_root(g, glo, ghi, g_tol);
        if (th >= 1.0) return Located{s_, y_, f_};
        Located out;
        dense_at(th, out);
        out.f = f_;
        return out;
    }

    // The state at s within the last accepted step, from its dense output (7th order).
    void dense_state(double s, Vec& y) {
        prepare_dense();
        dense_y(h_prev_ != 0.0 ? (s - s_prev_) / h_prev_ : 1.0, y);
    }

private:
    // The 12 stages from (y, f = k1) over h: k_[2..12], the weighted sum bk_ = sum b_i k_i and
    // the 8th-order solution y1.
    void stages(const Vec& y, const Vec& f, double h, Vec& y1) {
        using namespace dop853;
        Vec t = this->stage_vector();  // (the stage states: only the components the right-hand side reads)
        auto at = [&](const auto& slope) { this->stage_state(t, y, h, slope); };
        at(a21 * f);
        eval(t, k_[2]);
        at(a31 * f + a32 * k_[2]);
        eval(t, k_[3]);
        at(a41 * f + a43 * k_[3]);
        eval(t, k_[4]);
        at(a51 * f + a53 * k_[3] + a54 * k_[4]);
        eval(t, k_[5]);
        at(a61 * f + a64 * k_[4] + a65 * k_[5]);
        eval(t, k_[6]);
        at(a71 * f + a74 * k_[4] + a75 * k_[5] + a76 * k_[6]);
        eval(t, k_[7]);
        at(a81 * f + a84 * k_[4] + a85 * k_[5] + a86 * k_[6] + a87 * k_[7]);
        eval(t, k_[8]);
        at(a91 * f + a94 * k_[4] + a95 * k_[5] + a96 * k_[6] + a97 * k_[7] + a98 * k_[8]);
        eval(t, k_[9]);
        at(a101 * f + a104 * k_[4] + a105 * k_[5] + a106 * k_[6] + a107 * k_[7] + a108 * k_[8] + a109 * k_[9]);
        eval(t, k_[10]);
        at(a111 * f + a114 * k_[4] + a115 * k_[5] + a116 * k_[6] + a117 * k_[7] + a118 * k_[8] + a119 * k_[9] +
           a1110 * k_[10]);
        eval(t, k_[11]);
        at(a121 * f + a124 * k_[4] + a125 * k_[5] + a126 * k_[6] + a127 * k_[7] + a128 * k_[8] + a129 * k_[9] +
           a1210 * k_[10] + a1211 * k_[11]);
        eval(t, k_[12]);
        bk_ = b1 * f + b6 * k_[6] + b7 * k_[7] + b8 * k_[8] + b9 * k_[9] + b10 * k_[10] + b11 * k_[11] + b12 * k_[12];
        y1 = y + h * bk_;
    }

    // Dense output of the last accepted step (asked for before the next step: k_ still holds
    // that step's stages), with the three extra stages.
    void prepare_dense() {
        if (dense_ready_) return;
        using namespace dop853;
        const double h = h_prev_;
        const Vec& y = y_prev_;
        const Vec& k1 = f_prev_;
        const Vec& k13 = f_;  // f at the step's end
        // the stages k_[..] belong to the last attempt; after an accepted step that is this step
        Vec t = this->stage_vector(), k14, k15, k16;
        auto at = [&](const auto& slope) { this->stage_state(t, y, h, slope); };
        at(a141 * k1 + a147 * k_[7] + a148 * k_[8] + a149 * k_[9] + a1410 * k_[10] + a1411 * k_[11] + a1412 * k_[12] +
           a1413 * k13);
        eval(t, k14);
        at(a151 * k1 + a156 * k_[6] + a157 * k_[7] + a158 * k_[8] + a1511 * k_[11] + a1512 * k_[12] + a1513 * k13 +
           a1514 * k14);
        eval(t, k15);
        at(a161 * k1 + a166 * k_[6] + a167 * k_[7] + a168 * k_[8] + a169 * k_[9] + a1613 * k13 + a1614 * k14 +
           a1615 * k15);
        eval(t, k16);
        const Vec ydiff = y_ - y, bspl = h * k1 - ydiff;
        r_[0] = y, r_[1] = ydiff, r_[2] = bspl, r_[3] = ydiff - h * k13 - bspl;
        const Vec* ks[12] = {&k1, &k_[6], &k_[7], &k_[8], &k_[9], &k_[10], &k_[11], &k_[12], &k13, &k14, &k15, &k16};
        for (int row = 0; row < 4; ++row) {
            Vec acc = Vec::Zero();
            for (int j = 0; j < 12; ++j) acc += d[row][j] * *ks[j];
            r_[4 + row] = h * acc;
        }
        dense_ready_ = true;
    }
    // y(s_prev + th h) and dy/ds from the dense polynomial
    // r0 + th (r1 + th1 (r2 + th (r3 + th1 (r4 + th (r5 + th1 (r6 + th r7)))))), th1 = 1 - th.
    void dense(double th, Vec& y, Vec& dy) const {
        const double th1 = 1.0 - th;
        Vec p = r_[7], dp = Vec::Zero();
        for (int k = 6; k >= 0; --k) {
            const bool odd = (k % 2) == 1;  // the factor after r1, r3, r5 is th1 (the nesting above)
            const double m = odd ? th1 : th, dm = odd ? -1.0 : 1.0;
            dp = dm * p + m * dp;
            p = r_[k] + m * p;
        }
        y = p;
        dy = dp / h_prev_;
    }
    // y alone (the same nesting).
    void dense_y(double th, Vec& y) const {
        const double th1 = 1.0 - th;
        y = r_[7];
        for (int k = 6; k >= 0; --k) y = r_[k] + ((k % 2) == 1 ? th1 : th) * y;
    }
    // The components the right-hand side reads alone (the same nesting; the rest left as they are).
    void dense_y_inputs(double th, Vec& y) const {
        constexpr int K = Base::kStageInputs;
        const double th1 = 1.0 - th;
        y.template head<K>() = r_[7].template head<K>();
        for (int k = 6; k >= 0; --k) y.template head<K>() = r_[k].template head<K>() + ((k % 2) == 1 ? th1 : th) * y.template head<K>();
    }
    // One component of the dense output (the same nesting).
    double dense_component(double th, int i) const {
        const double th1 = 1.0 - th;
        double p = r_[7][i];
        for (int k = 6; k >= 0; --k) p = r_[k][i] + ((k % 2) == 1 ? th1 : th) * p;
        return p;
    }
    // The step fraction of g's sign change on the dense output (g(y, f) changes sign from glo to ghi).
    template <class G>
    double dense_root(G&& g, double glo, double ghi, double g_tol) {
        prepare_dense();
        Vec y, f;
        if constexpr (reads_rhs_inputs_only<std::remove_cvref_t<G>>)
            y.template tail<N - Base::kStageInputs>().setZero();  // (never read)
        auto gt = [&](double th) {
            if constexpr (reads_rhs_inputs_only<std::remove_cvref_t<G>>) {
                dense_y_inputs(th, y);
                return g(y);
            } else if constexpr (std::is_invocable_v<G&, const Vec&>) {
                dense_y(th, y);  // g(y): no derivative needed
                return g(y);
            } else {
                dense(th, y, f);
                return g(y, f);
            }
        };
        return bracketed_root(gt, 0.0, 1.0, glo, ghi, std::max(g_tol, event_root_tolerance(set_.rtol, glo, ghi)));
    }
    // Regula falsi (RootBracket) on the step fraction th in [lo, hi] for g(th); returns the
    // fraction past the change.
    template <class G>
    double bracketed_root(G&& g, double lo, double hi, double glo, double ghi, double g_tol = 0.0) {
        if ((glo > 0) == (ghi > 0)) return hi;
        RootBracket b{lo, hi, glo, ghi};
        for (int k = 0; k < 100 && b.hi - b.lo > 1e-14; ++k) {
            const double th = b.next();
            const double gv = g(th);
            if (std::abs(gv) <= g_tol && b.past(gv)) return th;
            b.update(th, gv);
        }
        return b.hi;
    }
    // The dense output's state at the fraction th of the last step (f left to the caller).
    void dense_at(double th, Located& out) {
        out.s = s_prev_ + th * h_prev_;
        dense_y(th, out.y);
        ++stats_.event_iterations;
    }
    // The state after a full step of length h from the start of the last step. Its stages
    // overwrite the step's, which only the dense output needed (prepared first).
    void full_step(double h, Located& out) {
        prepare_dense();
        out.s = s_prev_ + h;
        stages(y_prev_, f_prev_, h, out.y);
        eval(out.y, out.f);
        ++stats_.event_iterations;
    }

    Vec k_[13];   // stages 2..12 of the last attempt (index = stage)
    Vec bk_;      // sum b_i k_i of the last attempt
    Vec r_[8];    // dense output coefficients of the last accepted step
    bool dense_ready_ = false;
    EventState event_state_ = EventState::full_step;
};

}  // namespace fiberstick::numerics
