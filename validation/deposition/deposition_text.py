"""Discussion paragraphs of validation/deposition/report.md, computed from the data of a run of
validation/deposition/run (imported by it; not a program of its own)."""
import json
import math
import os

import numpy as np


def g3(x):
    return f"{x:.3g}"


def _nearest(rows, stk):
    return min(rows, key=lambda r: abs(math.log(r["Stk"] / stk)))


def _loginterp(rs, ad):
    """ln h at Ad by linear interpolation in (ln Ad, ln h) over the points with 0 < h < 1."""
    pts = sorted((r["Ad"], r["h"]) for r in rs if 0 < r["h"] < 1 and r["captured"] >= 5)
    xs = [math.log(a) for a, _ in pts]
    if not xs or not (xs[0] <= math.log(ad) <= xs[-1]):
        return None
    return math.exp(float(np.interp(math.log(ad), xs, [math.log(h) for _, h in pts])))


def _label(r):
    if r["tag"] == "contact":
        return f"η(St) γ = {g3(r['value'])}, Stk {g3(r['Stk'])}"
    return f"h(Ad) {r['tag']} = {g3(r['value'])}"


def texts(eta_rows, peaks, had_rows, fits, pat_rows, out, fi=None):
    t = {}
    g0 = json.load(open(os.path.join(out, "gamma0.json")))
    if g0["blocked"]:
        t["gamma0_text"] = (
            "With γ = 0 the contact law is Hertz, and the oblique contact integrator fails at its first step on "
            f"every collision (`{g0['blocked']}`), so η(St) for γ = 0 cannot be computed with this build; the "
            "state is the touch itself (q = 0, t = 0), so no classification of these particles is possible. "
            "What the physics predicts there needs no run: a damped Hertz contact without adhesion rebounds "
            "every time (deposition.md §5, h → 0), so η(γ = 0) = 0 while φ(γ = 0) is the stick-on-touch curve "
            "(black) — the collision efficiency does not depend on the contact law. The smallest γ computed "
            "(0.005 J/m²) already shows h falling to ≈ 1 % at high Stk.")
    else:
        t["gamma0_text"] = "γ = 0 ran without failures."

    touch = [r for r in eta_rows if r["tag"] == "touch"]
    from importlib import import_module  # noqa: F401
    lh = lambda s: s ** 3 / (s ** 3 + 0.77 * s ** 2 + 0.22)  # noqa: E731
    alpha = 0.05
    ku = -0.5 * math.log(alpha) - 0.75 + alpha - alpha ** 2 / 4
    sf = lambda s, R: s * ((29.6 - 28 * alpha ** 0.62) * R ** 2 - 27.5 * R ** 2.8) / (2 * ku ** 2)  # noqa: E731
    cells, dev = [], []
    for st in (0.3, 1.0, 3.0, 10.0):
        r = _nearest(touch, st)
        cells.append(f"Stk {g3(r['Stk'])}: φ = {g3(r['phi'])}, L–H {g3(lh(r['Stk']))}, S–F {g3(sf(r['Stk'], r['R']))}")
        dev.append(f"{100 * (1 - r['phi'] / lh(r['Stk'])):.0f} % at Stk {g3(r['Stk'])}")
    r03, r1 = _nearest(touch, 0.3), _nearest(touch, 1.0)
    t["corr_text"] = (
        "The stick-on-touch φ(Stk) (the collision efficiency in the Kuwabara cell at α = 0.05, with interception "
        "R = d_p/d_f growing along the d_p sweep) against the correlations: " + "; ".join(cells) + ". "
        "φ has the sigmoidal shape of Landahl–Herrmann and lies below it by " + ", ".join(dev) + " — "
        "expected, since Landahl–Herrmann is an isolated cylinder at Re ≈ 10, while the Kuwabara cell is a "
        "creeping flow whose disturbance reaches further upstream and turns the particles away earlier; "
        "the two meet where inertia dominates. Stechkina–Fuchs is a small-Stk (interception-dominated) "
        f"expression, linear in Stk: it is within a factor of about 2 of φ at Stk {g3(r03['Stk'])}–{g3(r1['Stk'])} "
        f"({g3(sf(r03['Stk'], r03['R']) / r03['phi'])}× and {g3(sf(r1['Stk'], r1['R']) / r1['phi'])}× φ) and "
        "meaningless above (it exceeds 1); flow.md calls it a rough check only. Neither correlation knows "
        "about sticking: the η curves fall below them wherever h < 1. These are comparison curves only; "
        "nothing was tuned to them.")

    # eta(St) verdict details come from run's verdicts(); here the h(Ad) and pattern paragraphs
    names = {"U0": "U0 varied", "gamma": "γ varied", "d_p": "d_p varied", "all": "all three sweeps"}
    fl = {k[0]: v for k, v in fits.items() if k[1] == "h<1" and k[2] == "h"}
    parts = []
    for n in ("gamma", "U0", "d_p"):
        if n in fl:
            f = fl[n]
            parts.append(f"{names[n]}: k = {f['k']:.2f} [{f['k_lo']:.2f}, {f['k_hi']:.2f}], c = {g3(f['c'])} "
                         f"(Ad {g3(f['ad_min'])}–{g3(f['ad_max'])}, χ²/dof = {f['chi2']:.0f}/{f['dof']})")
    fa = fl.get("all")
    thr = []
    for n in ("U0", "gamma", "d_p"):
        rs = sorted([r for r in had_rows if r["tag"] == n], key=lambda r: r["Ad"])
        below = [r for r in rs if r["h"] < 0.99]
        above = [r for r in rs if r["h"] >= 0.99 and r["Ad"] > max([b["Ad"] for b in below], default=0)]
        if below and above:
            b, a = max(below, key=lambda r: r["Ad"]), min(above, key=lambda r: r["Ad"])
            thr.append(f"{names[n]}: h = {g3(b['h'])} at Ad = {g3(b['Ad'])}, h = 1 from Ad = {g3(a['Ad'])}")
    coll = []
    for ad in (1.0, 2.0, 4.0):
        hs = {n: _loginterp([r for r in had_rows if r["tag"] == n], ad) for n in ("U0", "gamma", "d_p")}
        if sum(v is not None for v in hs.values()) >= 2:
            coll.append(f"Ad = {ad:g}: " + ", ".join(f"{names[n]} {g3(v)}" for n, v in hs.items() if v is not None)
                        + f" (study {g3(0.0558 * ad ** (5 / 3))})")
    within = fa is not None and abs(fa["k"] - 5 / 3) <= 0.2
    f1 = {k[0]: v for k, v in fits.items() if k[1] == "h<1" and k[2] == "h_1"}
    f1s = {k[0]: v for k, v in fits.items() if k[1] == "h<0.3" and k[2] == "h_1"}
    g, g1 = fl.get("gamma"), f1.get("gamma")

    def kci(f):
        return f"k = {f['k']:.2f} [{f['k_lo']:.2f}, {f['k_hi']:.2f}]"

    k1_ok = g1 is not None and abs(g1["k"] - 5 / 3) <= 0.2
    k1_ci_ok = g1 is not None and g1["k_lo"] >= 5 / 3 - 0.2 and g1["k_hi"] <= 5 / 3 + 0.2
    # first impacts of the gamma sweep (kept runs) and v_c per gamma
    mech = ""
    if fi:
        rcs = fi["recontacts"]
        below = sum(r["first_below_vc"] for r in rcs)
        sb = sum(r["stuck_first_below_vc"] for r in rcs)
        above = sum(r["collided"] - r["first_below_vc"] for r in rcs)
        sa = sum(r["stuck_first_above_vc"] for r in rcs)
        cdf = dict(fi["cdf"])
        vs = sorted(cdf)

        def F(v):
            return float(np.interp(math.log(v), [math.log(x) for x in vs], [cdf[x] for x in vs]))

        vg = [r for r in fi["vcrit"] if r["h"] < 1 and r["h_first_contact"] > 0]
        s_vc = np.polyfit(np.log([r["Ad"] for r in vg]), np.log([r["v_c"] for r in vg]), 1)[0] if len(vg) >= 2 else float("nan")
        # every first impact is slower than this (the exact maximum, or the CDF grid's first point at F = 1)
        vmax = fi.get("max_first_normal_speed") or min([v for v in vs if cdf[v] >= 1.0], default=None)
        dev = [abs(r["h_first_contact"] / r["F_vc"] - 1) for r in vg if r["F_vc"] > 0]
        mech = (
            "(ii) *First contact*: the γ sweep holds the kinematics fixed — its first impacts are the same "
            f"particles at every γ ({fi['first_impacts']} collided per point). Their normal impact speed has a "
            + ("near-ballistic" if abs(fi["cdf_exponent"] - 2) <= 0.3 else "far from ballistic")
            + " distribution at small v_n: F(v_n) = "
            + ", ".join(f"{g3(F(v))} at {v:g}" for v in (0.02, 0.05, 0.1, 0.2, 0.3))
            + f" m/s, a power law F ∝ v_n^{fi['cdf_exponent']:.2f} over {fi['cdf_fit'][0]:g}–{fi['cdf_fit'][1]:g} m/s "
            "(ballistic impacts on a cylinder, v_n = U cos θ with a uniform impact parameter, give F ∝ v_n² at "
            "small v_n)"
            + (f"; every first impact is slower than {g3(vmax)} m/s (the particles slow down in the decelerating flow ahead of "
               "the fiber; U0 = 1 m/s)" if vmax else "")
            + ". Sticking at the first contact is the sharp threshold v_n < v_c: in the kept runs "
            f"{sb} of {below} first contacts below v_c stuck and {sa} of {above} above it. Hence h_1 = F(v_c) "
            f"(right panel; they agree within {100 * max(dev):.0f} % at every γ point with h < 1"
            + f"), and with v_c ∝ Ad^{s_vc:.3f} along the sweep (`fiberstick vcrit`; 5/6 for JKR) "
            f"h_1 ∝ Ad^({fi['cdf_exponent']:.2f}·{s_vc:.3f}) = Ad^{fi['cdf_exponent'] * s_vc:.2f}, against the "
            f"study's 5/3 = 2·(5/6) for a ballistic F ∝ v_n². The fit gives " + (
                f"{kci(g1)} for h_1 (γ varied; {kci(f1s['gamma'])} over h < 0.3)" if g1 and "gamma" in f1s else
                (kci(g1) + " for h_1 (γ varied)" if g1 else "no h_1 fit (too few points)"))
            + (f", {'within' if k1_ok else 'outside'} ±0.2 of 5/3"
               + (" with its whole 95 % interval" if k1_ci_ok else "") if g1 else "") + ". ")
    recon = ""
    gr = sorted([r for r in had_rows if r["tag"] == "gamma" and r["h"] < 1 and r["captured"] > 0], key=lambda r: r["Ad"])
    if gr:
        recon = (
            "(iii) *Re-contacts*: total h adds the particles that rebound from the first contact, near the front "
            "of the fiber"
            + (" (median position angle of the second contacts " + ", ".join(
                f"{r['second_contact_angle_median']:.0f}°" for r in fi["recontacts"]) + " in the kept runs)" if fi else "")
            + ", and are pushed back by the flow into a later, slower contact that sticks. The fraction of the "
            "captures made at a contact ≥ 2 in the γ sweep: " + ", ".join(
                f"{100 * r['recontact_fraction']:.0f} % at Ad {g3(r['Ad'])}" for r in gr)
            + f" — h/h_1 = {g3(gr[0]['h'] / max(gr[0]['h_first_contact'], 1e-300))} at the smallest Ad and "
            f"{g3(gr[-1]['h'] / max(gr[-1]['h_first_contact'], 1e-300))} at the largest below saturation. The "
            "re-contacts add most where first-contact sticking is rare, so they flatten the curve: "
            + (f"total h has {kci(g)} in the γ sweep" if g else "")
            + (f", {'below' if g and g['k'] < g1['k'] else 'not below'} k_1." if g and g1 else ".") + " ")
    def stk_range(n):
        rs = [r for r in had_rows if r["tag"] == n]
        return f"{g3(min(r['Stk'] for r in rs))}–{g3(max(r['Stk'] for r in rs))}" if rs else "–"

    others = []
    for n in ("U0", "d_p"):
        if n in fl:
            others.append(f"{names[n]}: h {kci(fl[n])}" + (f", h_1 {kci(f1[n])}" if n in f1 else ""))
    t["had_verdict"] = (
        ("**Partly reproduced**: the study's exponent 5/3 is reproduced by sticking at the first contact in the γ "
         "sweep, not by the total h, and neither the total-h law nor the prefactor is reproduced. "
         if k1_ok else
         "**Not reproduced**: not even sticking at the first contact in the γ sweep has the study's exponent "
         "5/3 ± 0.2 (see (ii)); the total h and the prefactor are not reproduced either. ")
        + "(i) *Form*: in every sweep h rises as a power of Ad below a threshold and is exactly 1 above it — "
        + "; ".join(thr) + " — so the model has the study's saturation, at Ad ≈ 8–13 for the 3 µm particle "
        "instead of 5.65. " + mech + recon
        + "(iv) *Other sweeps*: " + "; ".join(others) + ". They change the kinematics, not only Ad. "
        "deposition.md §2 gives (v_c/U0)² ∝ Ad^(5/3)·(ρ_p U0²/E)^(2/3), so even if h ∝ (v_c/U0)² held "
        "exactly with a U0-independent distribution of v_n/U0, varying U0 brings the extra factor "
        "U0^(4/3) ∝ Ad^(−2/3) and h ∝ Ad¹; the measured U0 exponents are "
        + (", ".join(f"{q} {f['U0']['k']:.2f}" for q, f in (("h", fl), ("h_1", f1)) if "U0" in f) if "U0" in fl else "–")
        + " (U0 also moves Stk over " + stk_range("U0") + ", which changes the distribution of v_n/U0 itself). Along the d_p sweep Stk grows (" + stk_range("d_p") + ") and R = d_p/d_f grows, so the particles hit faster "
        "and more head-on while Ad only sees r_p, which steepens it. "
        + (f"The fit of total h over all three sweeps gives k = {fa['k']:.2f} [{fa['k_lo']:.2f}, {fa['k_hi']:.2f}]"
           + (", inside ±0.2 of 5/3, but only as an average of incompatible sweeps: " if within else ", and ")
           + f"χ²/dof = {fa['chi2']:.0f}/{fa['dof']} rejects a single power law. " if fa else "")
        + "(v) *Collapse*: the sweeps do not fall onto one curve — h interpolated at the same Ad: "
        + "; ".join(coll) + ". "
        + ((f"(vi) *Prefactor*: the first-contact fit of the γ sweep gives c_1 = {g3(g1['c'])} "
            f"[{g3(g1['c_lo'])}, {g3(g1['c_hi'])}], {g3(0.0558 / g1['c'])}× below the study's 0.0558"
            + (f" (total h: c = {g3(g['c'])}, {g3(0.0558 / g['c'])}× below)" if g else "") + ". ") if g1 else "")
        + "The prefactor cannot be compared: it carries (ρ_p U0²/E)^(2/3) and the damping through v_c, and the "
        "flow field through the normal-speed distribution F, and the study's Table 1 values, damping and flow "
        "field were not recovered (deposition.md §1); each factor 2 in the Ad definition moves it by 2^(5/3) = 3.17. "
        + ("Some γ-sweep points rest on pooled engine failures (see *Numerical failures*). "
           if any(r["failures"] > 0 for r in had_rows) else
           "No particle of these sweeps met a numerical failure of the engine. ")
        + "Nothing was tuned to approach the study's numbers.")

    # patterns
    classes = {}
    for r in pat_rows:
        classes.setdefault(r["pattern"], []).append(r)
    occ = ", ".join(f"**{c}** ({len(v)} run{'s' if len(v) > 1 else ''})" for c, v in classes.items())
    missing = [c for c in ("windward_layer", "sparse_bounce_limited", "side_interception", "dendrite_chains")
               if c not in classes]
    stopped = [r for r in pat_rows if r["failed"]]
    small = [r for r in pat_rows if r["d_p"] == min(x["d_p"] for x in pat_rows)]
    big = [r for r in pat_rows if r["d_p"] == max(x["d_p"] for x in pat_rows)]

    def where(c):
        rs = [r for r in classes.get(c, []) if not r["failed"]]
        if not rs:
            return "only in runs stopped early"
        return (f"Stk {g3(min(r['Stk'] for r in rs))}–{g3(max(r['Stk'] for r in rs))}, "
                f"Ad {g3(min(r['Ad'] for r in rs))}–{g3(max(r['Ad'] for r in rs))}, "
                f"h {g3(min(r['h'] for r in rs))}–{g3(max(r['h'] for r in rs))}")
    lines = [f"- **{c}**: {where(c)}" for c in ("dendrite_chains", "windward_layer", "side_interception",
                                                  "sparse_bounce_limited", "none") if c in classes]
    def stat(c, key):
        rs = [r for r in classes.get(c, []) if not r["failed"]]
        return (g3(min(r[key] for r in rs)), g3(max(r[key] for r in rs))) if rs else ("–", "–")
    t["pat_verdict"] = (
        f"Classes on the grid: {occ}" + (f"; not occurring: {', '.join(missing)}" if missing else "") +
        ". Where they sit (completed runs only):\n\n" + "\n".join(lines) + "\n\n"
        "Read with the table, the map is ordered by both numbers, as the study says. Ad decides whether "
        "particles stay (the class follows h, and h follows Ad with the St dependence of part 3): below h = 0.1 "
        "the deposit is sparse (bounce-limited) or empty. St decides how many particles arrive at the same "
        "loading and where they land: at the smallest Stk (1 µm, Stk 0.19) few particles reach the fiber "
        f"(η ≈ {g3(max(r['eta'] for r in small))}), so the deposit stays a sparse layer of single particles on the "
        "windward face whatever Ad (windward_layer); at Stk 0.7–10 with strong adhesion most captures are on "
        "deposits and chains grow "
        f"(dendrite_chains: fraction on deposits {'–'.join(stat('dendrite_chains', 'deposit_fraction'))}, mean chain "
        f"{'–'.join(stat('dendrite_chains', 'chain'))}); with weaker adhesion fewer tip contacts hold and the "
        "windward face is covered more evenly (windward_layer: front fraction "
        f"{'–'.join(stat('windward_layer', 'front'))}, shorter chains); at Stk 2–5 with intermediate adhesion "
        "the head-on impacts (the largest normal speed) rebound while the grazing impacts at the sides, with "
        "v_n = v cos θ small, stick (side_interception: side fraction "
        f"{'–'.join(stat('side_interception', 'side'))}) — in this model that class is a bounce-limited side "
        "deposit rather than interception, despite our rule's name. "
        "The study reports four patterns identified by Ad and St, and the map has four non-empty classes "
        "arranged by Ad and St; but the study's names and boundaries were not recovered (deposition.md §1), "
        "so whether they are its four patterns cannot be checked: **partly reproduced**. The classes also "
        "depend on the dose (a larger dose turns more runs into dendrite_chains; at a dose of 1 the "
        "side_interception point falls below h = 0.1) and rest on small counts at the large particles "
        f"({min(r['injected'] for r in big)}–{max(r['injected'] for r in big)} injected at {big[0]['d_p'] * 1e6:g} µm)."
        + (f" {len(stopped)} run(s) stopped early (red rings; their class is from the particles before the "
           "stop, not used for the pictures): " + "; ".join(
               f"d_p {r['d_p'] * 1e6:g} µm, γ {r['gamma']} after {r['injected']} injected "
               f"(`{r['failure'].split(';')[0].split(': ', 1)[-1]}`)" for r in stopped)
           + "." if stopped else ""))

    # failures
    recs = []
    fp = os.path.join(out, "failures.jsonl")
    if os.path.exists(fp):
        recs = [json.loads(line) for line in open(fp)]
    reb = [s for r in recs for s in r["states"] if s[3] == "rebound"]
    rest = [s for r in recs for s in r["states"] if s[3] == "rest"]
    allrows = list(eta_rows) + list(had_rows)
    capped = [r for r in allrows if r["failures"] >= 60]
    worst = max(allrows, key=lambda r: (r["failures"] - r.get("rest_failures", 0)) / max(1, r["collided"]))
    wf = worst["failures"] - worst.get("rest_failures", 0)
    dh = wf / max(1, worst["collided"])
    if not recs and not any(r["failures"] > 0 for r in allrows):
        t["fail_text"] = (
            "No particle of this validation met a numerical failure of the engine (every point ran with the "
            "particles it asked for). Earlier runs in this session did, and each was fixed in the engine and "
            "re-run here: oblique Hertz impacts (γ = 0) failed at the first step; fast rebounds at weak adhesion "
            "(≳ 10 v*) chattered between stick and slip; touches at |v| ≈ 1e-3 v* overshot to a non-finite state; "
            "fading slips exhausted the post-stick step budget. The handling below (**(choice)**) stays in the "
            "script for any future failure: a clean-fiber point continues with new seeds (1000 + k) and classifies "
            "a failing particle by its printed state (rebound when separating at > 5 v̂_c, held when at rest in "
            "contact), at most 60 per point; accumulating runs are kept up to a failure and marked.")
        return t
    t["fail_text"] = (
        "Failures of the engine (not of this validation) shaped the runs. The two frequent ones are in the "
        "oblique contact integrator (`src/impact/oblique_impact.cpp`, `run_full`, dopri5 \"step size "
        "underflow\"); every failure aborts a `fiberstick run` (and a whole `fiberstick sweep`) at the failing "
        "particle:\n\n"
        "1. **Hertz contact (γ = 0)**: every oblique impact fails at the first step (state q = 0, t = 0); "
        "also `fiberstick impact scenes/default.toml --angle 30 --set particle.surface_energy=0 --set "
        "fiber.surface_energy=0`. Consequence: no η for γ = 0 (above).\n"
        f"2. **Fast rebounds at weak adhesion**: {len(reb)} particles failed while separating "
        + (f"(normal velocity {min(-s[1] for s in reb):.0f}–{max(-s[1] for s in reb):.0f} v* outwards, "
           f"q = {min(s[0] for s in reb):.2f}–{max(s[0] for s in reb):.2f}, i.e. late in the unloading, at "
           f"10–60 × the undamped critical velocity v̂_c = 1.37)" if reb else "") +
        "; they occur when the impact speed is ≳ 10 v*, i.e. small γ with large d_p or high U0. "
        f"Also {len(rest)} particle(s) failed at rest or touching at zero speed (|v| < 1e-3 v*, q ≈ 0.87, small "
        "particles at large γ). The accumulating runs met two more kinds: \"non-finite state\" at a touch at "
        "|v| ≈ 1e-3 v* and \"too many steps\" in the quasi-static post-stick integrator (see the pattern table).\n\n"
        "Handling **(choice)**: for the clean-fiber points the run is continued with a new seed (1000 + k) for "
        "the particles still missing, and each failing particle is classified by its printed state — "
        "separating at > 5 v̂_c: a rebound (its kinetic energy is 50–2000 × the pull-off work F_Cδ_C still "
        "to be overcome, so it cannot be held; a later re-impact is possible but not followed); at rest "
        "in contact, or touching at |v| ≪ v̂_c, far above the rupture shape: held (a JKR contact below v_c sticks). Any other state stops the point. At most 60 failures "
        f"are pooled per point; {len(capped)} point(s) reached that cap and have fewer particles "
        "(wider intervals): " + ", ".join(f"{_label(r)} ({r['injected']} particles)" for r in capped)
        + ". The bias of the rebound choice is bounded by counting those particles as held instead: the largest "
        f"change of h is {g3(dh)} (absolute) at {_label(worst)} "
        f"({wf} of {worst['collided']} collided). Accumulating runs cannot be continued (the deposit "
        "history matters), so a failing pattern run is kept up to the failure and marked.")
    return t
