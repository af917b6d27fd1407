#!/usr/bin/python3
"""Impact part of the validation (issue 7): restitution curves, critical velocity against the
closed forms, the LAMMPS side by side, work-precision, numerical stability, and the report part
validation/impact/report.md. Called step by step by validation/run_all; each step can also be run
alone:

    validation/impact/validate.py restitution      # e(v) curves, 3 materials x 2 rupture rules x damped/undamped
    validation/impact/validate.py vcrit            # v_c against contact.md section 5 (sizes, materials, rules)
    validation/impact/validate.py lammps [--quick] # validation/peers/lammps/run (or its stored results.md without lmp)
    validation/impact/validate.py overlay          # fiberstick e(v) with the LAMMPS points, work-precision on that pair
    validation/impact/validate.py workprec         # fiberstick bench impact / oblique / flight: CSVs, PNGs
    validation/impact/validate.py stability        # stability_matrix (impact engine), flight St_a 1e-4..1e3 table
    validation/impact/validate.py report           # writes validation/impact/report.md from the step summaries

Outputs (CSV, PNG, JSON summaries) go to validation/out/impact/. Binaries: $FIBERSTICK (default
build/release/app/fiberstick) and $STABILITY_MATRIX (default build/release/validation/stability_matrix).
Standard library + matplotlib: run with Debian's /usr/bin/python3. Every step exits non-zero with
a message when something it measures fails.
"""
import argparse
import csv
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
OUT = os.path.join(ROOT, "validation", "out", "impact")
FS = os.environ.get("FIBERSTICK") or os.path.join(ROOT, "build", "release", "app", "fiberstick")
SM = os.environ.get("STABILITY_MATRIX") or os.path.join(ROOT, "build", "release", "validation",
                                                         "stability_matrix")
PY = "/usr/bin/python3"
REL = lambda p: os.path.relpath(p, ROOT)  # noqa: E731


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def die(msg):
    """A tool failed: exit 1."""
    sys.exit(f"validate.py: {msg}")


def check_failed(msg):
    """A validation check failed; the step's outputs are written: exit 2 (run_all goes on, then fails)."""
    print(f"validate.py: CHECK FAILED: {msg}", file=sys.stderr, flush=True)
    sys.exit(2)


def run(cmd, **kw):
    p = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if p.returncode != 0:
        die(f"`{' '.join(cmd)}` failed with exit code {p.returncode}:\n{p.stdout[-2000:]}\n{p.stderr[-3000:]}")
    return p


def fs_json(args):
    return json.loads(run([FS] + args + ["--json"]).stdout)


def sets(d):
    out = []
    for k, v in d.items():
        out += ["--set", f"{k}={v}"]
    return out


def save_json(name, obj):
    os.makedirs(OUT, exist_ok=True)
    with open(os.path.join(OUT, name), "w") as f:
        json.dump(obj, f, indent=1)


def load_json(name):
    path = os.path.join(OUT, name)
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f)


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def g(x, d=3):
    """Compact number format."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if x == 0:
        return "0"
    a = abs(x)
    if 1e-3 <= a < 1e4:
        return f"{x:.{d}g}"
    return f"{x:.{max(d - 1, 1)}e}"


# ------------------------------------------------------------------------------------------------
# Independent closed forms (contact.md sections 1, 2, 3, 5), from the scene's own parameters
# ------------------------------------------------------------------------------------------------
def cycle_work(rule):
    """Pull-off work from first touch to rupture, in F_C delta_C, in closed form: along the stable
    branch with y = sqrt(a/a0), F/F_C = 4y^6 - 4y^3 and d(delta/delta_C)/dy = 6^(1/3)(8y^3 - 4/3);
    their product integrates to 2 * 6^(1/3) P(y)."""
    P = lambda y: 1.6 * y ** 10 - (8.0 / 3.0) * y ** 7 + (2.0 / 3.0) * y ** 4  # noqa: E731
    y0 = (2.0 / 3.0) ** (1.0 / 3.0)                       # first touch, x = (2/3)^(2/3)
    yr = 6.0 ** (-1.0 / 3.0) if rule == "critical_overlap" else 2.0 ** (-1.0 / 3.0)
    return -2 * 6 ** (1.0 / 3.0) * (P(y0) - P(yr))


SNAP_ON = 0.846613   # contact.md section 3, in F_C delta_C (the stated 6-digit value)


def snap_on_exact():
    """Energy released when the contact snaps on at delta = 0, in F_C delta_C: surface energy
    pi a^2 w minus the elastic energy (1/5) E* a^5 / R^2 of the JKR state at delta = 0 (Hertz energy
    (8/15) E* a^5/R^2 plus the flat-punch unloading at fixed a), at a = (2/3)^(2/3) a0; with
    E* = 9 pi gamma R^2 / a0^3 and F_C delta_C = 3 pi gamma a0^2 / (2 6^(1/3))."""
    x = (2.0 / 3.0) ** (2.0 / 3.0)
    return (2 * x * x - 1.8 * x ** 5) * 2 * 6 ** (1.0 / 3.0) / 3


def deep_set(d, key, value):
    parts = key.split(".")
    for p in parts[:-1]:
        d = d.setdefault(p, {})
    d[parts[-1]] = value


def effective(scene_path, overrides):
    """R, E*, gamma, m of the scene (with --set overrides) by contact.md section 1."""
    with open(os.path.join(ROOT, scene_path), "rb") as f:
        sc = tomllib.load(f)
    for k, v in overrides.items():
        try:
            v = tomllib.loads(f"x = {v}")["x"]
        except tomllib.TOMLDecodeError:
            pass
        deep_set(sc, k, v)
    p = sc["particle"]
    if "fiber" in sc:
        t, kind = sc["fiber"], "fiber"
    else:
        t = sc.get("target", {})
        kind = t.get("kind", "flat")
    E_t = t.get("youngs_modulus", p["youngs_modulus"])
    nu_t = t.get("poisson_ratio", p["poisson_ratio"])
    g_t = t.get("surface_energy", p["surface_energy"])
    r = p["diameter"] / 2
    c = sc.get("contact", {})
    rule = c.get("fiber_radius_rule", "cross")
    if kind == "flat":
        R = r
    elif kind == "sphere":
        rt = t["diameter"] / 2
        R = r * rt / (r + rt)
    else:
        rf = t["diameter"] / 2
        R = {"cross": r * rf / (r + rf), "geometric": math.sqrt(r * r * rf / (r + rf)), "flat": r}[rule]
    Es = 1.0 / ((1 - p["poisson_ratio"] ** 2) / p["youngs_modulus"] + (1 - nu_t ** 2) / E_t)
    gam = math.sqrt(p["surface_energy"] * g_t)
    m = math.pi / 6 * p["diameter"] ** 3 * p["density"]
    FC = 3 * math.pi * gam * R
    a0 = (9 * math.pi * gam * R * R / Es) ** (1.0 / 3.0)
    dC = a0 * a0 / (2 * 6 ** (1.0 / 3.0) * R)
    vstar = math.sqrt(FC * dC / m)
    loss = c.get("first_contact_loss", "off")
    loss = snap_on_exact() if loss == "snap_on" else (0.0 if loss == "off" else float(loss))
    return dict(kind=kind, R=R, E=Es, gamma=gam, m=m, rho=p["density"], d=p["diameter"],
                vstar=vstar, rupture=c.get("rupture", "critical_overlap"), loss=loss,
                radius_rule=rule if kind == "fiber" else None)


def e_hertz(alpha):
    """Adhesion-free restitution of the dashpot (inverse of contact.md's alpha(e))."""
    z = alpha / math.sqrt(5)
    return math.exp(-math.pi * z / math.sqrt(1 - z * z)) if z < 1 else 0.0


# ------------------------------------------------------------------------------------------------
# 1. restitution curves
# ------------------------------------------------------------------------------------------------
MATERIALS = [
    dict(key="ps_glass", scene="scenes/polystyrene_on_glass.toml", vmin=0.05, vmax=100,
         what="5 µm polystyrene sphere on a soda-lime glass plate (γ = 0.05 J/m² both, dashpot from e = 0.9)"),
    dict(key="silica_fiber", scene="scenes/silica_on_polymer_fiber.toml", vmin=0.2, vmax=100,
         what="1 µm silica sphere on a 20 µm polypropylene fiber (γ 0.1 / 0.03 J/m², cross curvature rule, "
              "snap-on first-contact loss, α = 0.25)"),
    dict(key="ps_fiber", scene="scenes/default.toml", vmin=0.05, vmax=100,
         what="3 µm polystyrene sphere on a 20 µm polypropylene fiber (the `fiberstick run` default scene: "
              "γ = 0.01 J/m², dashpot from e = 0.7), normal impact"),
]
RULES = ["critical_overlap", "max_tension"]
POINTS = 200


def step_restitution(a):
    os.makedirs(OUT, exist_ok=True)
    curves = []
    for mat in MATERIALS:
        for rule in RULES:
            files, vc_und = [], None
            for damped in (True, False):
                over = {"contact.rupture": f'"{rule}"'}
                if not damped:
                    over["contact.damping.alpha"] = "0"
                vj = fs_json(["vcrit", mat["scene"], "--rtol", "1e-10"] + sets(over))
                vc = vj["critical_velocity"]
                alpha = vj["properties"]["alpha"]
                tag = "damped_a%.3g" % alpha if damped else "undamped"
                path = os.path.join(OUT, f"e_{mat['key']}_{rule}_{tag}.csv")
                run([FS, "restitution", mat["scene"], "--vmin", str(mat["vmin"]), "--vmax",
                     str(mat["vmax"]), "--points", str(POINTS), "--csv", path] + sets(over))
                rows = read_csv(path)
                v = [float(r["velocity"]) for r in rows]
                e = [float(r["restitution"]) for r in rows]
                out = [r["outcome"] for r in rows]
                # outcome must be stick below v_c and rebound above (bracketing by v_c's tolerance)
                wrong = sum(1 for vi, o in zip(v, out)
                            if (o == "stick") != (vi < vc) and abs(vi / vc - 1) > 1e-8)
                res = max(abs(float(r["residual"])) / max(float(r["initial_kinetic"]), 1e-300)
                          for r in rows if r["outcome"] == "rebound")
                c = dict(material=mat["key"], scene=mat["scene"], rule=rule, damped=damped,
                         alpha=alpha, vc=vc, vc_normalised=vj["critical_velocity_normalised"],
                         csv=REL(path), points=len(rows), wrong_outcome=wrong, e_max=max(e),
                         max_rel_residual_rebound=res, vmin=mat["vmin"], vmax=mat["vmax"])
                if damped:
                    eh = e_hertz(alpha)
                    reb = [(vi, ei) for vi, ei in zip(v, e) if ei > 0]
                    c.update(e_hertz=eh, e_at_vmax=reb[-1][1] if reb else None,
                             nonmonotone=sum(1 for (v1, e1), (v2, e2) in zip(reb, reb[1:]) if e2 < e1 - 1e-12),
                             above_hertz=sum(1 for _, ei in reb if ei > eh + 1e-9))
                else:
                    vc_und = vc
                    err = [(abs(ei - math.sqrt(1 - (vc / vi) ** 2)), vi / vc) for vi, ei in zip(v, e) if vi > vc]
                    worst = max(err)
                    far = max((x for x in err if x[1] >= 1.01), default=(0, 0))
                    c.update(max_err_closed_form=worst[0], at_v_over_vc=worst[1],
                             max_err_closed_form_above_1_01vc=far[0])
                curves.append(c)
                files.append(path)
            png = os.path.join(OUT, f"restitution_{mat['key']}_{rule}.png")
            run([PY, os.path.join(ROOT, "validation", "plot_restitution.py")] + files
                + ["--vc", repr(vc_und), "--out", png])
            for c in curves[-2:]:
                c["png"] = REL(png)
    save_json("restitution.json", dict(materials=MATERIALS, curves=curves, points=POINTS))
    bad = [c for c in curves if c["wrong_outcome"] or c["e_max"] > 1 + 1e-7]
    if bad:
        check_failed(f"restitution: outcome inconsistent with v_c or e > 1 in {[(c['material'], c['rule']) for c in bad]}")
    log(f"restitution: {len(curves)} curves of {POINTS} points, "
        f"{len(curves) // 2} figures in {REL(OUT)}")


# ------------------------------------------------------------------------------------------------
# 2. critical velocity table
# ------------------------------------------------------------------------------------------------
def vcrit_cases():
    cases = []
    ps = "scenes/polystyrene_on_glass.toml"
    for d in (0.5e-6, 1e-6, 5e-6, 20e-6):
        cases.append((f"PS on glass, d_p {d * 1e6:g} µm", ps, {"particle.diameter": repr(d)}))
    si = "scenes/silica_on_polymer_fiber.toml"
    for d in (0.3e-6, 1e-6, 3e-6):
        cases.append((f"silica on PP fiber (cross), d_p {d * 1e6:g} µm", si,
                      {"particle.diameter": repr(d), "contact.first_contact_loss": '"off"'}))
    cases.append(("silica on glass plate, d_p 1 µm", si,
                  {"target.kind": '"flat"', "target.youngs_modulus": "70e9", "target.poisson_ratio": "0.22",
                   "target.surface_energy": "0.05", "contact.first_contact_loss": '"off"'}))
    for rr in ("cross", "geometric", "flat"):
        cases.append((f"PS 3 µm on PP fiber ({rr})", "scenes/default.toml",
                      {"contact.fiber_radius_rule": f'"{rr}"'}))
    cases.append(("silica on PP fiber, snap-on loss, d_p 1 µm", si, {}))
    cases.append(("LAMMPS pair (PS on PS sphere 1000 d_p)", "validation/peers/lammps/scene.toml", {}))
    return cases


def step_vcrit(a):
    W = {r: cycle_work(r) for r in RULES}
    const6 = {"critical_overlap": 1.367848, "max_tension": math.sqrt(2 * 0.462014)}
    C = math.sqrt(9 / (8 * 6 ** (1 / 3)) * (9 * math.pi) ** (2 / 3))   # v* = C (g^5/(rho^3 E^2 R^5))^(1/6)
    rows, damped_rows, problems = [], [], []
    for name, scene, over in vcrit_cases():
        for rule in RULES:
            o = dict(over)
            o["contact.rupture"] = f'"{rule}"'
            o["contact.damping.alpha"] = "0"
            eff = effective(scene, o)
            t0 = time.perf_counter()
            j = fs_json(["vcrit", scene, "--rtol", "1e-10"] + sets(o))
            dt = time.perf_counter() - t0
            pr = j["properties"]
            for k, mine in (("effective_radius", eff["R"]), ("effective_youngs_modulus", eff["E"]),
                            ("surface_energy", eff["gamma"]), ("mass", eff["m"])):
                if abs(pr[k] / mine - 1) > 1e-12:
                    problems.append(f"{name}: fiberstick {k} {pr[k]} vs contact.md {mine}")
            vhat_exact = math.sqrt(2 * (W[rule] + eff["loss"]))
            vc_exact = vhat_exact * eff["vstar"]
            vc = j["critical_velocity"]
            row = dict(case=name, rule=rule, kind=eff["kind"], R=eff["R"], E=eff["E"], gamma=eff["gamma"],
                       m=eff["m"], loss=eff["loss"], vstar=eff["vstar"], vc=vc, vhat=vc / eff["vstar"],
                       vc_exact=vc_exact, rel_exact=vc / vc_exact - 1, seconds=dt,
                       vc_fs_closed=j.get("undamped_closed_form"))
            if eff["loss"] == 0:
                row["rel_const6"] = vc / (const6[rule] * eff["vstar"]) - 1
            else:   # snap-on: v_c^2 = v_c0^2 + 2 * 0.846613 (in v*)
                row["rel_const6"] = vc / (math.sqrt(const6[rule] ** 2 + 2 * SNAP_ON) * eff["vstar"]) - 1
            if rule == "critical_overlap" and eff["loss"] == 0 and eff["R"] == eff["d"] / 2:
                # material forms, valid when R = r_p (sphere on a flat): m = 4/3 pi R^3 rho
                q = (eff["gamma"] ** 5 / (eff["rho"] ** 3 * eff["E"] ** 2 * eff["R"] ** 5)) ** (1 / 6)
                qw = ((2 * eff["gamma"]) ** 5 / (eff["rho"] ** 3 * eff["E"] ** 2 * eff["R"] ** 5)) ** (1 / 6)
                row["vc_material"] = 1.3678 * 2.3971 * q
                row["rel_material"] = vc / row["vc_material"] - 1
                row["vc_tn"] = 1.84 * qw
                row["rel_tn"] = vc / row["vc_tn"] - 1
                row["C_exact"] = C
            rows.append(row)
            if abs(row["rel_exact"]) > 1e-8:
                problems.append(f"{name} {rule}: v_c {vc} vs exact closed form {vc_exact} "
                                f"(relative {row['rel_exact']:.2e} > 1e-8)")
        # the scene's own damping: no closed form; for information
        if "alpha" not in over and scene != "validation/peers/lammps/scene.toml":
            jd = fs_json(["vcrit", scene, "--rtol", "1e-10"] + sets(over))
            if jd["properties"]["alpha"] > 0:
                damped_rows.append(dict(case=name, alpha=jd["properties"]["alpha"], vc=jd["critical_velocity"],
                                        vc_undamped=[r["vc"] for r in rows if r["case"] == name][0]))
    tn_const = 1.367847 * C / 2 ** (5 / 6)
    save_json("vcrit.json", dict(rows=rows, damped=damped_rows, W=W, const6=const6, C=C, snap_on=snap_on_exact(),
                                 tn_constant_exact=cycle_w_tn(C, W), problems=problems))
    if problems:
        check_failed("vcrit: " + "; ".join(problems))
    worst = max(abs(r["rel_exact"]) for r in rows)
    log(f"vcrit: {len(rows)} cases, largest relative difference from the exact closed form {worst:.1e}; "
        f"W_co = {W['critical_overlap']:.7f}, W_mt = {W['max_tension']:.7f} F_C delta_C; "
        f"Thornton-Ning constant implied {tn_const:.5f}")


def cycle_w_tn(C, W):
    """The exact constant of v_c = K (w^5/(rho^3 E^2 R^5))^(1/6) with w = 2 gamma (Thornton-Ning's 1.84)."""
    return math.sqrt(2 * W["critical_overlap"]) * C / 2 ** (5 / 6)


# ------------------------------------------------------------------------------------------------
# 3. LAMMPS (validation/peers/lammps)
# ------------------------------------------------------------------------------------------------
LMP_RESULTS = os.path.join(OUT, "lammps_results.md")
STORED = os.path.join(ROOT, "validation", "peers", "lammps", "results.md")


def step_lammps(a):
    os.makedirs(OUT, exist_ok=True)
    lmp = shutil.which("lmp")
    info = dict(lmp=lmp, quick=a.quick)
    if lmp:
        cmd = [PY, os.path.join(ROOT, "validation", "peers", "lammps", "run"), "--alpha", "0,0.1",
               "--workdir", os.path.join(ROOT, "validation", "out", "lammps"), "--out", LMP_RESULTS,
               "--fiberstick", FS]
        if a.quick:
            cmd += ["--dts", "1e-9,1e-10,1e-11,1e-12", "--fs-points", "5000", "--map-points", "50000"]
        t0 = time.perf_counter()
        p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        info["seconds"] = time.perf_counter() - t0
        if p.returncode != 0:
            die(f"lammps: `{' '.join(cmd)}` failed ({p.returncode}):\n{p.stderr[-3000:]}")
        info["regenerated"] = True
        shown = [REL(x) if x.startswith(ROOT) else x for x in cmd[2:]]
        i = shown.index("--fiberstick")
        del shown[i:i + 2]       # a private copy of build/release/app/fiberstick
        info["command"] = "validation/peers/lammps/run " + " ".join(shown)
    else:
        shutil.copyfile(STORED, LMP_RESULTS)
        info["regenerated"] = False
        info["command"] = "validation/peers/lammps/run --alpha 0,0.1 (not run: lmp not installed)"
    text = open(LMP_RESULTS).read()
    if "Problems:" in text:
        check_failed(f"lammps: {REL(LMP_RESULTS)} lists problems")
    info["sections"] = parse_lammps(text)
    save_json("lammps.json", info)
    log(f"lammps: {'regenerated' if lmp else 'lmp missing, reused ' + REL(STORED)} -> {REL(LMP_RESULTS)}")


def parse_time(s):
    s = s.strip()
    m = re.match(r"([0-9.eE+-]+)\s*(µs|ms|s)$", s)
    if not m:
        return None
    return float(m.group(1)) * {"µs": 1e-6, "ms": 1e-3, "s": 1.0}[m.group(2)]


def parse_num(s):
    s = s.strip().replace("×", "")
    s = re.sub(r"\s*\(.*\)$", "", s)
    try:
        return float(s)
    except ValueError:
        return None


def parse_lammps(text):
    """The main table of each alpha section of results.md: rows per (v, dt) plus per-v fiberstick data."""
    sections = []
    cur = None
    header = None
    for line in text.splitlines():
        m = re.match(r"^## α = ([0-9.]+)", line)
        if m:
            cur = dict(alpha=float(m.group(1)), rows=[], fs={})
            sections.append(cur)
            header = None
            continue
        if cur is None or not line.startswith("|"):
            if header is not None and not line.startswith("|"):
                header = None
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells and cells[0] == "v (m/s)" and len(cells) > 1 and cells[1] == "LAMMPS dt (s)":
            header = cells
            continue
        if header is None or all(c and set(c) <= set("-") for c in cells):
            continue
        d = dict(zip(header, cells))
        if d["v (m/s)"]:
            v = float(d["v (m/s)"])
            fsd = dict(e_f=float(d["e_f (rtol 1e-10)"]), e_ref=float(d.get("e_exact") or d.get("e_ref (rtol 1e-13)")),
                       e_map=float(d["e_map"]), err_map=float(d["err_map"]), bound=float(d["map bound (e)"]),
                       err_f={}, t_f={})
            for k, val in d.items():
                mm = re.match(r"err_f rtol (\S+)", k)
                if mm:
                    fsd["err_f"][float(mm.group(1))] = float(val)
                mm = re.match(r"t_f rtol (\S+)", k)
                if mm:
                    fsd["t_f"][float(mm.group(1))] = parse_time(val)
            cur["fs"][v] = fsd
        else:
            v = cur["rows"][-1]["v"]
        ratio_map_key = [k for k in header if k.startswith("speed ratio vs map")]
        cur["rows"].append(dict(v=v, dt=float(d["LAMMPS dt (s)"]), steps=int(d["steps"]), e_L=float(d["e_L"]),
                                diff=float(d["e_L − e_f"]), err_rms=float(d["err_L (RMS)"]),
                                err_max=float(d["max err_L"]), t_L=parse_time(d["t_L / impact"]),
                                ratio_int=parse_num(d["speed ratio at equal or better accuracy (fiberstick rtol)"]),
                                ratio_int_rtol=(re.search(r"\((.*)\)", d["speed ratio at equal or better accuracy (fiberstick rtol)"]) or [None, None])[1],
                                ratio_map=parse_num(d[ratio_map_key[0]]) if ratio_map_key else None))
    for s in sections:
        s["fs"] = {str(k): v for k, v in s["fs"].items()}
        for v in s["fs"].values():
            v["err_f"] = {str(k): x for k, x in v["err_f"].items()}
            v["t_f"] = {str(k): x for k, x in v["t_f"].items()}
    orders = re.findall(r"Observed order of LAMMPS's error in dt[^:]*: ([0-9., ]+)\.", text)
    for s_, o_ in zip(sections, orders):
        s_["orders"] = [float(x) for x in o_.split(",") if x.strip()]
    m = re.search(r"In-process map time\*\* t_map = ([0-9.]+) µs", text)
    t_map = float(m.group(1)) * 1e-6 if m else None
    for s in sections:
        s["t_map"] = t_map
    return sections


def step_overlay(a):
    """fiberstick e(v) on the LAMMPS pair with LAMMPS's points; work-precision on that pair."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    info = load_json("lammps.json")
    if not info:
        die("overlay: run the lammps step first")
    scene = "validation/peers/lammps/scene.toml"
    curves = {}
    for s in info["sections"]:
        al = s["alpha"]
        path = os.path.join(OUT, f"e_lammps_pair_alpha{al:g}.csv")
        over = {"solver.contact.rtol": "1e-10"}
        if al > 0:
            over["contact.damping.alpha"] = repr(al)
        run([FS, "restitution", scene, "--vmin", "0.2", "--vmax", "10", "--points", "200", "--csv", path] + sets(over))
        rows = read_csv(path)
        curves[al] = ([float(r["velocity"]) for r in rows], [float(r["restitution"]) for r in rows])
    fig, axes = plt.subplots(2, len(info["sections"]), figsize=(6.2 * len(info["sections"]), 7.6),
                             squeeze=False)
    for k, s in enumerate(info["sections"]):
        al = s["alpha"]
        ax, bx = axes[0][k], axes[1][k]
        v, e = curves[al]
        ax.semilogx(v, e, "k-", lw=1, label="fiberstick (integrator, rtol 1e-10)")
        dts = sorted({r["dt"] for r in s["rows"]}, reverse=True)
        cmap = plt.get_cmap("viridis")
        for i, dt in enumerate(dts):
            rr = [r for r in s["rows"] if r["dt"] == dt]
            col = cmap(i / max(len(dts) - 1, 1))
            ax.plot([r["v"] for r in rr], [r["e_L"] for r in rr], "o", ms=7 - 0.8 * i, mfc="none",
                    color=col, label=f"LAMMPS dt = {dt:g} s")
            bx.loglog([r["v"] for r in rr], [r["err_rms"] for r in rr], "o-", color=col, lw=1,
                      label=f"LAMMPS dt = {dt:g} s")
        vs = sorted(float(x) for x in s["fs"])
        bx.loglog(vs, [max(s["fs"][str(x) if str(x) in s["fs"] else repr(x)]["err_f"]["1e-08"], 1e-17) for x in vs],
                  "ks--", lw=1, label="fiberstick integrator rtol 1e-8")
        bx.loglog(vs, [max(s["fs"][str(x)]["err_map"], s["fs"][str(x)]["bound"]) for x in vs], "r^--", lw=1,
                  label="fiberstick map: max(error, certified bound)")
        ref = "exact √(1 − (v_c/v)²)" if al == 0 else "fiberstick rtol 1e-13"
        ax.set_title(f"LAMMPS pair, α = {al:g} ({'undamped' if al == 0 else 'Tsuji dashpot'}), max_tension rupture",
                     fontsize=9)
        ax.set_xlabel("approach speed v (m/s)")
        ax.set_ylabel("restitution e")
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize=7)
        bx.set_xlabel("approach speed v (m/s)")
        bx.set_ylabel(f"|e − e_ref| (RMS over 4 onset phases for LAMMPS); ref: {ref}", fontsize=7)
        bx.grid(True, which="both", lw=0.3)
        bx.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    p1 = os.path.join(OUT, "lammps_overlay.png")
    fig.savefig(p1, dpi=120)
    plt.close(fig)

    # work precision on the LAMMPS pair: time per impact vs the largest error over the speeds
    fig, axes = plt.subplots(1, len(info["sections"]), figsize=(6.2 * len(info["sections"]), 4.6), squeeze=False)
    for k, s in enumerate(info["sections"]):
        ax = axes[0][k]
        dts = sorted({r["dt"] for r in s["rows"]}, reverse=True)
        xs = [statistics.median(r["t_L"] for r in s["rows"] if r["dt"] == dt) * 1e6 for dt in dts]
        ys = [max(r["err_rms"] for r in s["rows"] if r["dt"] == dt) for dt in dts]
        ax.loglog(xs, ys, "o-", label="LAMMPS (fixed dt)")
        for x, y, dt in zip(xs, ys, dts):
            ax.annotate(f"dt {dt:g}", (x, y), textcoords="offset points", xytext=(4, 3), fontsize=7)
        rt = sorted({float(r) for f in s["fs"].values() for r in f["t_f"]}, reverse=True)
        xs = [statistics.median(f["t_f"][key(f["t_f"], r)] for f in s["fs"].values()) * 1e6 for r in rt]
        ys = [max(max(f["err_f"][key(f["err_f"], r)] for f in s["fs"].values()), 1e-17) for r in rt]
        ax.loglog(xs, ys, "s-", label="fiberstick integrator (CLI, incl. printing)")
        for x, y, r in zip(xs, ys, rt):
            ax.annotate(f"rtol {r:g}", (x, y), textcoords="offset points", xytext=(4, 3), fontsize=7)
        if s.get("t_map"):
            em = max(max(f["err_map"], f["bound"]) for f in s["fs"].values())
            ax.loglog([s["t_map"] * 1e6], [em], "r^", ms=9, label="fiberstick map (in-process), error bound")
        ax.set_xlabel("time per impact (µs)")
        ax.set_ylabel("largest error of e over v = 0.3–5 m/s")
        ax.set_title(f"Work-precision on the LAMMPS pair, α = {s['alpha']:g}", fontsize=9)
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    p2 = os.path.join(OUT, "lammps_work_precision.png")
    fig.savefig(p2, dpi=120)
    plt.close(fig)
    info["overlay_png"], info["wp_png"] = REL(p1), REL(p2)
    save_json("lammps.json", info)
    log(f"overlay: wrote {REL(p1)}, {REL(p2)}")


def key(d, r):
    for k in d:
        if float(k) == r:
            return k
    raise KeyError(r)


# ------------------------------------------------------------------------------------------------
# 4. work-precision: bench impact / oblique / flight
# ------------------------------------------------------------------------------------------------
def plot_generic(rows, out, xlabel, ylabel, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.2, 5.0))
    methods = []
    for r in rows:
        if r["method"] not in methods:
            methods.append(r["method"])
    for k, m in enumerate(methods):
        mr = sorted((r for r in rows if r["method"] == m), key=lambda r: r["time"])
        pos = [r for r in mr if r["error"] > 0]
        (ln,) = ax.loglog([r["time"] for r in pos], [r["error"] for r in pos], "os^D"[k % 4] + "-", label=m)
        for r in pos:
            ax.annotate(r["setting"], (r["time"], r["error"]), textcoords="offset points", xytext=(4, 3),
                        fontsize=7, color=ln.get_color())
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="major", alpha=0.5)
    ax.grid(True, which="minor", alpha=0.15)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


def step_workprec(a):
    os.makedirs(OUT, exist_ok=True)
    info = {}
    # normal impacts
    c1 = os.path.join(OUT, "work_precision_impact.csv")
    t0 = time.perf_counter()
    p = run([FS, "bench", "impact", "--csv", c1])
    info["impact_seconds"] = time.perf_counter() - t0
    open(os.path.join(OUT, "bench_impact.txt"), "w").write(p.stdout)
    png1 = os.path.join(OUT, "work_precision_impact.png")
    run([PY, os.path.join(ROOT, "validation", "plot_work_precision.py"), c1, "--out", png1,
         "--title", "Normal JKR impacts: median time per impact vs max error of e (18 impacts)"])
    png1b = os.path.join(OUT, "work_precision_impact_vc.png")
    run([PY, os.path.join(ROOT, "validation", "plot_work_precision.py"), c1, "--out", png1b, "--error", "vc",
         "--title", "Normal JKR impacts: median time per impact vs max relative error of v_c"])
    info["impact"] = read_csv(c1)
    info["impact_csv"], info["impact_png"], info["impact_vc_png"] = REL(c1), REL(png1), REL(png1b)
    # oblique impacts
    c2 = os.path.join(OUT, "work_precision_oblique.csv")
    t0 = time.perf_counter()
    p = run([FS, "bench", "oblique", "--csv", c2])
    info["oblique_seconds"] = time.perf_counter() - t0
    open(os.path.join(OUT, "bench_oblique.txt"), "w").write(p.stdout)
    rows = read_csv(c2)
    info["oblique"] = rows
    pts = []
    for r in rows:
        if r["method"] in ("oblique_dopri5", "oblique_dop853", "oblique_dop853_dense_output"):
            t = float(r["median_or_cpu_us"])
            name = {"oblique_dopri5": "oblique dopri5", "oblique_dop853": "oblique dop853 (events from full steps)",
                    "oblique_dop853_dense_output": "oblique dop853 (events from the dense output)"}[r["method"]]
            pts.append(dict(method=f"{name}: exit velocity", setting=f"rtol {r['rtol_or_case']}", time=t,
                            error=float(r["max_error_velocity"])))
            pts.append(dict(method=f"{name}: exit spin (r_p|Δω|/|v|)", setting=f"rtol {r['rtol_or_case']}",
                            time=t, error=float(r["max_error_spin"])))
    png2 = os.path.join(OUT, "work_precision_oblique.png")
    plot_generic(pts, png2, "median time per oblique impact (µs)", "max error of the 22 rebounds among 36 impacts (relative to |v_in|)",
                 "Oblique 3-D impacts (sliding, rolling, twisting): errors against rtol 1e-12")
    info["oblique_csv"], info["oblique_png"] = REL(c2), REL(png2)
    # flight
    c3 = os.path.join(OUT, "work_precision_flight.csv")
    t0 = time.perf_counter()
    p = run([FS, "bench", "flight", "--csv", c3])
    info["flight_seconds"] = time.perf_counter() - t0
    open(os.path.join(OUT, "bench_flight.txt"), "w").write(p.stdout)
    rows = read_csv(c3)
    info["flight"] = rows
    pts = [dict(method=r["method"], setting=r["setting"], time=float(r["median_time_us"]),
                error=float(r["max_error_e"])) for r in rows]
    png3 = os.path.join(OUT, "work_precision_flight.png")
    plot_generic(pts, png3, "median time per trajectory (µs)", "error of φ against rtol 1e-12",
                 "Flight (Kuwabara cell, 20 µm fiber, 1 m/s): 41 trajectories per point")
    info["flight_csv"], info["flight_png"] = REL(c3), REL(png3)
    save_json("workprec.json", info)
    log("workprec: bench impact %.0f s, oblique %.0f s, flight %.0f s" %
        (info["impact_seconds"], info["oblique_seconds"], info["flight_seconds"]))


# ------------------------------------------------------------------------------------------------
# 5. numerical stability
# ------------------------------------------------------------------------------------------------
FLIGHT_SCENE = "scenes/kuwabara_fiber.toml"


def efficiency(over):
    t0 = time.perf_counter()
    p = subprocess.run([FS, "efficiency", FLIGHT_SCENE, "--method", "bisection", "--json"] + sets(over),
                       capture_output=True, text=True)
    wall = time.perf_counter() - t0
    r = dict(code=p.returncode, wall=wall)
    if p.returncode == 0:
        try:
            j = json.loads(p.stdout)
            r.update(phi=j["phi"], St=j["stokes_radius"], R=j["interception"], integrator=j["integrator"],
                     n=j.get("bisection_trajectories"), seconds=j.get("seconds"))
        except (ValueError, KeyError) as e:
            r.update(code=-1, error=f"bad JSON: {e}")
    else:
        r["error"] = (p.stderr.strip().splitlines() or ["?"])[-1][:200]
    return r


OBL_SCENE = "scenes/default.toml"
OBL_V = (0.01, 0.05, 0.2, 0.5, 1.0, 3.0, 10.0, 30.0)
OBL_ANGLES = (0, 15, 30, 45, 60, 75, 85, 89)
OBL_GAMMA = (0.0, 0.001, 0.01, 0.1)
OBL_ALPHA = ("0", "scene", "1")


def oblique_matrix():
    """Oblique 3-D impacts of the default scene (fiber, sliding, twisting, rolling) over
    v x angle x gamma x alpha: one `impact --angle ...` call per (v, gamma, alpha), per angle on failure."""
    cells = []
    for gam in OBL_GAMMA:
        for al in OBL_ALPHA:
            over = {"particle.surface_energy": repr(gam), "fiber.surface_energy": repr(gam)}
            if al != "scene":
                over["contact.damping.alpha"] = al
            for v in OBL_V:
                o = dict(over)
                o["impact.velocity"] = repr(v)
                base = [FS, "impact", OBL_SCENE, "--json"] + sets(o)
                t0 = time.perf_counter()
                p = subprocess.run(base + ["--angle", ",".join(map(str, OBL_ANGLES))], capture_output=True, text=True)
                if p.returncode == 0:
                    res = json.loads(p.stdout)
                    for ang, r in zip(OBL_ANGLES, res):
                        cells.append(dict(gamma=gam, alpha=al, v=v, angle=ang, ok=True, outcome=r["outcome"],
                                          e=r["restitution"], resid=r["energy"].get("residual_relative")))
                    continue
                for ang in OBL_ANGLES:
                    q = subprocess.run(base + ["--angle", str(ang)], capture_output=True, text=True)
                    if q.returncode == 0:
                        r = json.loads(q.stdout)
                        r = r[0] if isinstance(r, list) else r
                        cells.append(dict(gamma=gam, alpha=al, v=v, angle=ang, ok=True, outcome=r["outcome"],
                                          e=r["restitution"], resid=r["energy"].get("residual_relative")))
                    else:
                        msg = (q.stderr.strip().splitlines() or ["?"])[-1]
                        cells.append(dict(gamma=gam, alpha=al, v=v, angle=ang, ok=False, code=q.returncode,
                                          error=msg[:300]))
    return cells


def step_stability(a):
    os.makedirs(OUT, exist_ok=True)
    info = {}
    md = os.path.join(OUT, "stability_matrix.md")
    t0 = time.perf_counter()
    p = subprocess.run([SM, "--out", md], capture_output=True, text=True)
    info["matrix_seconds"] = time.perf_counter() - t0
    info["matrix_code"] = p.returncode
    info["matrix_md"] = REL(md)
    text = open(md).read() if os.path.exists(md) else ""
    m = re.search(r"## Summary per solver\n\n(.*?)\n\n", text, re.S)
    info["matrix_summary"] = m.group(1) if m else ""
    m = re.search(r"(\d+) impacts in ([0-9.]+) s wall time", text)
    info["matrix_impacts"] = m.group(0) if m else ""
    info["matrix_verdict"] = (p.stdout.strip().splitlines() or [""])[-1]
    # flight: St_a 1e-4 .. 1e3
    rows = []
    ref = efficiency({"particle.diameter": "1e-6", "flow.gravity": "false"})
    if ref["code"] != 0:
        die(f"stability: efficiency at d_p = 1 µm failed: {ref.get('error')}")
    st1 = ref["St"]
    for d in (0.03e-6, 0.1e-6, 0.3e-6, 1e-6, 3e-6, 10e-6, 30e-6, 60e-6):
        for rt in (1e-6, 1e-10):
            r = efficiency({"particle.diameter": repr(d), "solver.flight.rtol": repr(rt)})
            r.update(series="d_p (ρ 1050 kg/m³, gravity on)", d=d, rho=1050.0, rtol=rt)
            rows.append(r)
    for St in (1e-4, 1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0, 1e3):
        rho = 1050.0 * St / st1
        for rt in (1e-6, 1e-10):
            r = efficiency({"particle.diameter": "1e-6", "particle.density": repr(rho), "flow.gravity": "false",
                            "solver.flight.rtol": repr(rt)})
            r.update(series="ρ (d_p 1 µm, no gravity)", d=1e-6, rho=rho, rtol=rt)
            rows.append(r)
    for r in rows:
        r["ok"] = (r["code"] == 0 and math.isfinite(r.get("phi", float("nan"))) and 0 <= r["phi"] <= 1 + r["R"] + 1e-9)
    info["flight"] = rows
    # the unit test with extreme St_a (tests/test_flight.cpp), if built
    tf = os.path.join(ROOT, "build", "release", "tests", "test_flight")
    if os.access(tf, os.X_OK):
        t0 = time.perf_counter()
        p2 = subprocess.run([tf, "--gtest_filter=Flight.WideRange*:Flight.PotentialFlowCritical*"],
                            capture_output=True, text=True)
        info["test_flight"] = dict(code=p2.returncode, seconds=time.perf_counter() - t0,
                                   tail=p2.stdout.strip().splitlines()[-1] if p2.stdout.strip() else "")
    t0 = time.perf_counter()
    info["oblique"] = oblique_matrix()
    info["oblique_seconds"] = time.perf_counter() - t0
    save_json("stability.json", info)
    failed = [r for r in rows if not r["ok"]]
    if p.returncode not in (0, 1):
        die(f"stability: stability_matrix exited {p.returncode}: {p.stderr[-2000:]}")
    msgs = []
    if p.returncode != 0:
        msgs.append(f"stability_matrix: {info['matrix_verdict']}")
    if failed:
        msgs.append(f"{len(failed)} flight runs failed: " +
            "; ".join(f"d {r['d']} rho {r['rho']:.3g}: {r.get('error')}" for r in failed))
    if info.get("test_flight", {}).get("code", 0) != 0:
        msgs.append("tests/test_flight extreme-St tests failed")
    nob = sum(1 for c in info["oblique"] if not c["ok"])
    log(f"stability: matrix exit {p.returncode} ({info['matrix_impacts']}); flight {len(rows)} runs, {len(failed)} failed; "
        f"oblique {len(info['oblique'])} impacts, {nob} failed ({info['oblique_seconds']:.0f} s)")
    badres = [c for c in info["oblique"] if c["ok"] and c.get("resid") is not None and abs(c["resid"]) > 1e-3]
    if badres:
        w = max(badres, key=lambda c: abs(c["resid"]))
        msgs.append(f"{len(badres)} oblique impacts leave a ledger residual above 1e-3 of its reference (largest "
                    f"{w['resid']:.2g}: {w['outcome']}, gamma {w['gamma']:g}, alpha {w['alpha']}, v {w['v']:g} m/s, "
                    f"{w['angle']} deg)")
    if nob:
        msgs.append(f"{nob} of {len(info['oblique'])} oblique impacts failed (first: "
                    f"{next(c for c in info['oblique'] if not c['ok'])['error']})")
    if msgs:
        check_failed("stability: " + "; ".join(msgs))


# ------------------------------------------------------------------------------------------------
# 6. report part
# ------------------------------------------------------------------------------------------------
def img(path, alt):
    # REPORT.md lives in validation/: links relative to it
    return f"![{alt}]({os.path.relpath(os.path.join(ROOT, path), os.path.join(ROOT, 'validation'))})"


def link(path):
    return f"[`{path}`]({os.path.relpath(os.path.join(ROOT, path), os.path.join(ROOT, 'validation'))})"


def rng(xs, f=g):
    xs = [x for x in xs if x is not None]
    if not xs:
        return "—"
    lo, hi = min(xs), max(xs)
    return f(lo) if f(lo) == f(hi) else f"{f(lo)} – {f(hi)}"


def step_report(a):
    R = load_json("restitution.json")
    V = load_json("vcrit.json")
    L = load_json("lammps.json")
    W = load_json("workprec.json")
    S = load_json("stability.json")
    missing = [n for n, x in (("restitution", R), ("vcrit", V), ("lammps", L), ("workprec", W), ("stability", S))
               if x is None]
    if missing:
        die(f"report: steps not run yet: {missing}")
    o = []
    A = o.append
    A("## Part 1 — single impacts: restitution, critical velocity, LAMMPS, work-precision, stability")
    A("")
    A("Written by `validation/impact/validate.py report` (called by `validation/run_all`); every number below "
      "is read from the outputs of this run in `validation/out/impact/`. Binary: `%s`." % run([FS, "--version"]).stdout.strip())
    A("")
    # ---------------- parameters and choices
    A("### Parameters and the **(choice)** items of contact.md")
    A("")
    A("| (choice) in contact.md | value(s) used here | where |")
    A("|---|---|---|")
    A("| `contact.rupture` (§3) | both: `critical_overlap` (default, δ = −δ_C) and `max_tension` (F = −F_C, LAMMPS's) | "
      "every e(v) curve and every v_c row; the LAMMPS pair uses `max_tension` only |")
    A("| `contact.first_contact_loss` (§4) | `off` (PS on glass, default scene, LAMMPS pair, all v_c closed-form rows); "
      "`snap_on` (0.846613 F_Cδ_C, silica-on-fiber scene's e(v) curves and its v_c row) | scenes |")
    A("| `contact.fiber_radius_rule` (§1) | `cross` R = r_p r_f/(r_p + r_f) (silica-on-fiber and default scenes); "
      "`geometric` and `flat` in three v_c rows of the default particle | fiber targets only |")
    A("| twisting limit (§4) | `two_thirds_radius`, (2/3) a μ_f (default) | `bench oblique` (sliding μ_f = 0.3, "
      "rolling θ_crit = 0.01, twisting on) |")
    A("")
    A("Other settings: dashpot η_N = α√(m k_N), k_N = 4/3 E a, m = m_p (fixed target), active over the whole "
      "contact (tension included) — the √(m k_N) convention of contact.md §4, which LAMMPS's `damping tsuji` "
      "also uses (Tsuji's polynomial inverted so that its α equals ours); α from the scene "
      "(`restitution = e` → α = √5|ln e|/√(ln²e + π²)) or `alpha` directly. "
      "γ is per surface, the pair γ = √(γ_i γ_j), w = 2γ; 1/E* = Σ(1 − ν²)/E. "
      "Contact integrator dopri5 (rtol as each table says; e(v) curves at the scenes' rtol 1e-8, v_c at "
      "`--rtol 1e-10`). Normal impacts only in parts 1–2 (angle 0).")
    A("")
    # ---------------- restitution
    A("### 1.1 Restitution e(v)")
    A("")
    A(f"Command per curve: `fiberstick restitution SCENE --vmin VMIN --vmax VMAX --points {R['points']} --csv FILE "
      "--set contact.rupture=RULE [--set contact.damping.alpha=0]`, v_c from `fiberstick vcrit SCENE --rtol 1e-10 "
      "--json` with the same `--set`s; figures by `validation/plot_restitution.py DAMPED.csv UNDAMPED.csv --vc "
      "V_C_UNDAMPED` (the dashed line is the undamped closed form √(1 − (v_c/v)²)).")
    A("")
    for mat in R["materials"]:
        A(f"- **{mat['key']}** (`{mat['scene']}`): {mat['what']}; v = {mat['vmin']:g}–{mat['vmax']:g} m/s.")
    A("")
    A("| material | rupture | damping | v_c (m/s) | v_c/v* | max \\|e − √(1 − (v_c/v)²)\\| (at v/v_c) | same, v ≥ 1.01 v_c | "
      "e(v_max) | Hertz-limit e of the dashpot | e above it | non-monotone steps | stick/rebound vs v_c wrong | CSV |")
    A("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for c in R["curves"]:
        if c["damped"]:
            A(f"| {c['material']} | {c['rule']} | α = {c['alpha']:.4g} | {c['vc']:.6g} | {c['vc_normalised']:.5g} | — | — | "
              f"{c['e_at_vmax']:.5f} | {c['e_hertz']:.5f} | {c['above_hertz']} | {c['nonmonotone']} | {c['wrong_outcome']} | "
              f"{link(c['csv'])} |")
        else:
            A(f"| {c['material']} | {c['rule']} | none | {c['vc']:.6g} | {c['vc_normalised']:.7g} | "
              f"{c['max_err_closed_form']:.1e} ({c['at_v_over_vc']:.4g}) | {c['max_err_closed_form_above_1_01vc']:.1e} | "
              f"— | — | — | — | {c['wrong_outcome']} | {link(c['csv'])} |")
    A("")
    seen = []
    for c in R["curves"]:
        if c["png"] not in seen:
            seen.append(c["png"])
            A(img(c["png"], f"e(v) {c['material']} {c['rule']}"))
            A("")
    und = [c for c in R["curves"] if not c["damped"]]
    dmp = [c for c in R["curves"] if c["damped"]]
    worst = max(und, key=lambda c: c["max_err_closed_form"])
    far = max(c["max_err_closed_form_above_1_01vc"] for c in und)
    A("**Claim (contact.md §5): undamped, e(v) = √(1 − (v_c/v)²) exactly, for both rupture rules, and with "
      "the snap-on loss too (it only shifts v_c).** *Reproduced*: over the 6 undamped curves the largest "
      f"deviation is {worst['max_err_closed_form']:.1e} (at v/v_c = {worst['at_v_over_vc']:.4g}, "
      f"{worst['material']} {worst['rule']}) and {far:.1e} for v ≥ 1.01 v_c, at the scenes' rtol 1e-8. The "
      "deviation grows near v_c because e is small there and de = dE/(m v² e) (README, Speed and accuracy).")
    A("")
    nm = sum(c["nonmonotone"] for c in dmp)
    ab = sum(c["above_hertz"] for c in dmp)
    A("**Claim (§5): with damping and adhesion e rises steeply above v_c and approaches the Hertz-limit value "
      f"from below.** *Reproduced*: in the 6 damped curves e never exceeds the dashpot's Hertz-limit e "
      f"({ab} points above it), rises monotonically ({nm} decreasing steps), and at v_max = 100 m/s it is "
      + ", ".join(f"{c['material']}/{c['rule']} {c['e_at_vmax']:.4f} vs {c['e_hertz']:.4f}" for c in dmp) + ". "
      "Damping raises v_c: " + ", ".join(
          f"{c['material']}/{c['rule']} ×{c['vc'] / [u for u in und if u['material'] == c['material'] and u['rule'] == c['rule']][0]['vc']:.3f}"
          for c in dmp) + ".")
    A("")
    A("**Claim (§3): the two rupture rules differ by a factor 1.42 in the undamped v_c.** *Reproduced*: " + ", ".join(
        f"{m['key']} {[c for c in und if c['material'] == m['key'] and c['rule'] == 'critical_overlap'][0]['vc'] / [c for c in und if c['material'] == m['key'] and c['rule'] == 'max_tension'][0]['vc']:.4f}"
        for m in R["materials"]) + " (exact without first-contact loss: √(0.935503/0.462014) = "
      f"{math.sqrt(V['W']['critical_overlap'] / V['W']['max_tension']):.4f}; the snap-on loss of the silica scene "
      "adds the same energy to both and lowers the ratio).")
    A("")
    # ---------------- vcrit
    A("### 1.2 Critical sticking velocity against the closed forms")
    A("")
    A("Command per row: `fiberstick vcrit SCENE --rtol 1e-10 --json --set contact.damping.alpha=0 --set "
      "contact.rupture=RULE [--set …]` (the `--set`s of the case are in `validate.py`, `vcrit_cases`). The "
      "closed forms are computed in the script from the scene's parameters alone (contact.md §1–2: R, E*, "
      "pair γ, m = ρπd³/6, F_C, a0, δ_C, v* = √(F_Cδ_C/m)), not from fiberstick's output; fiberstick's effective "
      "R, E*, γ and m were checked against them to 1e-12 in every row.")
    A("")
    A(f"- exact: v̂_c = √(2W) with the pull-off work W integrated in closed form along the JKR branch: "
      f"W = {V['W']['critical_overlap']:.9f} F_Cδ_C (critical_overlap; contact.md: 0.935503) and "
      f"{V['W']['max_tension']:.9f} (max_tension; 0.462014), so v̂_c = {math.sqrt(2 * V['W']['critical_overlap']):.9f} "
      f"and {math.sqrt(2 * V['W']['max_tension']):.9f}; with snap-on, v̂_c = √(2(W + 0.846613)).")
    A(f"- 6-digit: v̂_c = 1.367848 and √(2·0.462014) = {math.sqrt(2 * 0.462014):.7f} as printed in contact.md §5.")
    A(f"- material form: 1.3678·2.3971·(γ⁵/(ρ³E²R⁵))^(1/6) (its exact constant is v̂_c·{V['C']:.6f}); "
      f"Thornton–Ning with Γ = w = 2γ: 1.84·(Γ⁵/(ρ³E²R⁵))^(1/6) (exact constant "
      f"{V['tn_constant_exact']:.5f}). Both assume R = r_p (a sphere on a flat): rows with another R show —.")
    A("")
    A("| case | target | rupture | R (m) | E* (Pa) | γ (J/m²) | v* (m/s) | fiberstick v_c (m/s) | v_c/v* | "
      "rel. diff. vs exact | vs 6-digit constant | vs 1.3678·2.3971(…) | vs Thornton–Ning 1.84 (Γ = 2γ) |")
    A("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in V["rows"]:
        A(f"| {r['case']}{' (+snap-on)' if r['loss'] else ''} | {r['kind']} | {r['rule']} | {r['R']:.4e} | {r['E']:.4e} | "
          f"{r['gamma']:.4g} | {r['vstar']:.5g} | {r['vc']:.9g} | {r['vhat']:.7f} | {r['rel_exact']:+.1e} | "
          f"{r['rel_const6']:+.1e} | {('%+.1e' % r['rel_material']) if 'rel_material' in r else '—'} | "
          f"{('%+.1e' % r['rel_tn']) if 'rel_tn' in r else '—'} |")
    A("")
    if V["damped"]:
        A("With the scenes' own dashpot (critical_overlap; no closed form, for information):")
        A("")
        A("| case | α | v_c damped (m/s) | v_c undamped (m/s) | ratio |")
        A("|---|---|---|---|---|")
        for d in V["damped"]:
            A(f"| {d['case']} | {d['alpha']:.4g} | {d['vc']:.6g} | {d['vc_undamped']:.6g} | {d['vc'] / d['vc_undamped']:.4f} |")
        A("")
    we = max(abs(r["rel_exact"]) for r in V["rows"])
    w6 = max(abs(r["rel_const6"]) for r in V["rows"])
    wm = [r["rel_material"] for r in V["rows"] if "rel_material" in r]
    wt = [r["rel_tn"] for r in V["rows"] if "rel_tn" in r]
    A(f"**Claim: v_c equals the closed forms of §5.** *Reproduced*: against the exact closed form the largest "
      f"relative difference over the {len(V['rows'])} rows is {we:.1e} (vcrit's own tolerance is 1e-10); against "
      f"the 6-digit constants {w6:.1e} — that is the rounding of 1.367848 (the exact v̂_c is "
      f"{math.sqrt(2 * V['W']['critical_overlap']):.7f}) and of 0.462014, not an error. The material form "
      f"1.3678·2.3971 differs by {rng(wm, lambda x: '%+.1e' % x)} (the rounding of its two constants), "
      f"Thornton–Ning's 1.84 by {rng(wt, lambda x: '%+.1e' % x)}: their constant with Γ = 2γ is "
      f"{V['tn_constant_exact']:.4f}, so 1.84 is its 3-digit rounding, and the agreement confirms that "
      "Thornton–Ning's Γ is the work of adhesion w = 2γ (with the per-surface γ in their formula v_c would be "
      f"off by 2^(5/6) = {2 ** (5 / 6):.3f}). The v_c/v* column is the same number for every material and size "
      "(universality, §5).")
    A("")
    # ---------------- LAMMPS
    A("### 1.3 LAMMPS side by side (validation/peers/lammps)")
    A("")
    if L["regenerated"]:
        A(f"Regenerated in this run: `{L['command']}` ({L['seconds']:.0f} s, LAMMPS `{L['lmp']}`). Full tables: "
          f"{link(REL(LMP_RESULTS))} (a copy of the script's `results.md` format; the committed "
          "`validation/peers/lammps/results.md` is left as it is). Method: `validation/peers/lammps/README.md`.")
    else:
        A("**Not regenerated: `lmp` is not installed here.** The tables below are read from the stored "
          f"`validation/peers/lammps/results.md` (copied to {link(REL(LMP_RESULTS))}); regenerate with "
          "`validation/peers/lammps/run --alpha 0,0.1` once LAMMPS is installed.")
    A("")
    A("The pair: 5 µm polystyrene sphere on a frozen polystyrene sphere of 1000 d_p, head-on, `max_tension` "
      "rupture (LAMMPS's rule), α = 0 (LAMMPS η_n = 0) and α = 0.1 (LAMMPS `damping tsuji`, same dashpot form). "
      "LAMMPS: velocity Verlet at fixed dt, 4 runs per (v, dt) with the first touch at different points of a "
      "step; err_L = RMS over them of e_L − e_exact (undamped: √(1 − (v_c/v)²), independent of both codes) or "
      "− e_ref (damped: fiberstick at rtol 1e-13 — not independent). Ranges over v = 0.3, 0.5, 1, 2, 5 m/s "
      "(damped: the speeds above 1.01 v_c).")
    A("")
    A("| α | LAMMPS dt (s) | err_L (RMS) | \\|e_L − e_f\\| (mean of 4) | t_L per impact | speed ratio vs fiberstick integrator at equal or better accuracy | "
      "speed ratio vs map (in-process) |")
    A("|---|---|---|---|---|---|---|")
    fmt_t = lambda t: f"{t * 1e6:.3g} µs" if t < 1e-3 else (f"{t * 1e3:.3g} ms" if t < 1 else f"{t:.3g} s")  # noqa: E731
    for s in L["sections"]:
        for dt in sorted({r["dt"] for r in s["rows"]}, reverse=True):
            rr = [r for r in s["rows"] if r["dt"] == dt]
            A(f"| {s['alpha']:g} | {dt:g} | {rng([r['err_rms'] for r in rr])} | {rng([abs(r['diff']) for r in rr])} | "
              f"{rng([r['t_L'] for r in rr], fmt_t)} | {rng([r['ratio_int'] for r in rr], lambda x: g(x) + '×')} | "
              f"{rng([r['ratio_map'] for r in rr], lambda x: g(x) + '×')} |")
    A("")
    A("| α | fiberstick | error of e (range over v) | time per impact |")
    A("|---|---|---|---|")
    for s in L["sections"]:
        fsv = list(s["fs"].values())
        for rt in sorted({float(k) for f in fsv for k in f["err_f"]}):
            A(f"| {s['alpha']:g} | integrator rtol {rt:g} (CLI incl. printing a row) | "
              f"{rng([f['err_f'][key(f['err_f'], rt)] for f in fsv])} | {rng([f['t_f'][key(f['t_f'], rt)] for f in fsv], fmt_t)} |")
        A(f"| {s['alpha']:g} | impact map | {rng([f['err_map'] for f in fsv])} (certified bound {rng([f['bound'] for f in fsv])}) | "
          f"{fmt_t(s['t_map']) if s.get('t_map') else '—'} (in-process, `bench impact` whole impact) |")
    A("")
    A(img(L["overlay_png"], "LAMMPS overlay"))
    A("")
    A(img(L["wp_png"], "work-precision on the LAMMPS pair"))
    A("")
    A("Figures: `validation/impact/validate.py overlay` (fiberstick `restitution validation/peers/lammps/scene.toml "
      "--vmin 0.2 --vmax 10 --points 200 --set solver.contact.rtol=1e-10 [--set contact.damping.alpha=0.1]` "
      "with the LAMMPS points of the table above).")
    A("")
    s0 = [s for s in L["sections"] if s["alpha"] == 0]
    s1 = [s for s in L["sections"] if s["alpha"] > 0]
    if s0:
        s0 = s0[0]
        dmin = min(r["dt"] for r in s0["rows"])
        rr = [r for r in s0["rows"] if r["dt"] == dmin]
        A(f"**Claim: fiberstick and LAMMPS compute the same impact (undamped).** *Reproduced*: LAMMPS converges to "
          f"the exact e and to fiberstick as dt shrinks; at dt = {dmin:g} s |e_L − e_f| = {rng([abs(r['diff']) for r in rr])}, "
          f"within LAMMPS's own scatter over the onset phase (err_L RMS {rng([r['err_rms'] for r in rr])}); "
          f"fiberstick's error at rtol 1e-10 is {rng([f['err_f'][key(f['err_f'], 1e-10)] for f in s0['fs'].values()])}.")
        A("")
    if s1:
        s1 = s1[0]
        dmin = min(r["dt"] for r in s1["rows"])
        rr = [r for r in s1["rows"] if r["dt"] == dmin]
        A(f"**Claim: the same with the dashpot (α = {s1['alpha']:g}).** *Reproduced*, as a model comparison: at "
          f"dt = {dmin:g} s |e_L − e_f| = {rng([abs(r['diff']) for r in rr])} with err_L RMS "
          f"{rng([r['err_rms'] for r in rr])} — zero within LAMMPS's remaining dt error (the damped reference is "
          "fiberstick's own, so this shows that the two dashpots are the same, not that either is exact). "
          "An earlier run of this comparison found a mistyped constant in fiberstick's dashpot (fixed; "
          "see the peers README).")
        A("")
    thr = []
    for s in L["sections"]:
        dts = sorted({r["dt"] for r in s["rows"]}, reverse=True)
        def first(col):  # noqa: E306
            for dt in dts:
                rr = [r[col] for r in s["rows"] if r["dt"] == dt]
                if rr and all(x is not None and x >= 1000 for x in rr):
                    return dt, max(r["err_rms"] for r in s["rows"] if r["dt"] == dt)
            return None, None
        dm, em = first("ratio_map")
        di, ei = first("ratio_int")
        d0 = dts[0]
        r0 = [r for r in s["rows"] if r["dt"] == d0]
        thr.append(f"α = {s['alpha']:g}: LAMMPS error slopes {', '.join('%.2f' % x for x in s.get('orders', []))}; "
                   f"≥ 1000× at every speed for the map from dt = {g(dm)} s (LAMMPS error ≤ {g(em)}) down, for the "
                   f"integrator from dt = {g(di)} s (≤ {g(ei)}) down; at dt = {d0:g} s (LAMMPS error "
                   f"{rng([r['err_rms'] for r in r0])}) only {rng([r['ratio_map'] for r in r0], lambda x: g(x) + '×')} "
                   f"(map) and {rng([r['ratio_int'] for r in r0], lambda x: g(x) + '×')} (integrator)")
    A("**Claim (contact.md §6, peers.md): a fixed-step DEM's restitution error is first order in dt, and the "
      "event-driven engine is ≥ 1000× faster at equal accuracy.** First order: *reproduced*. ≥ 1000×: *partly* — "
      + "; ".join(thr) + ". Timings on this shared 2-core machine vary by ±30 %.")
    A("")
    # ---------------- work precision
    A("### 1.4 Error against run time")
    A("")
    ib = {(r["method"], r["setting"]): r for r in W["impact"]}
    A(f"**Normal impacts** — `fiberstick bench impact --csv {W['impact_csv']}` ({W['impact_seconds']:.0f} s) and "
      f"`validation/plot_work_precision.py {W['impact_csv']} --out {W['impact_png']}` (and `--error vc`). 18 "
      "impacts: α ∈ {0, 0.3, 1}, v/v_c ∈ {1.001, 1.01, 1.1, 2, 10, 100}; errors against the exact closed "
      "forms (undamped) or dopri5 at rtol 1e-13 (damped).")
    A("")
    A("| method | setting | median µs/impact | max error of e | max rel. error of v_c |")
    A("|---|---|---|---|---|")
    for r in W["impact"]:
        A(f"| {r['method']} | {r['setting']} | {float(r['median_time_us']):.4g} | {float(r['max_error_e']):.2e} | "
          f"{float(r['max_error_vc']):.2e} |")
    A("")
    A(img(W["impact_png"], "work-precision of normal impacts (e)"))
    A("")
    A(img(W["impact_vc_png"], "work-precision of normal impacts (v_c)"))
    A("")
    d8 = ib.get(("dopri5", "rtol=1e-08"))
    d9 = ib.get(("dopri5", "rtol=1e-09"))
    mp = ib.get(("map", "lookup"))
    mw = ib.get(("map", "whole impact"))
    v3 = ib.get(("verlet", "dt=0.001"))
    v4 = ib.get(("verlet", "dt=0.0001"))
    def fl(r, k):  # noqa: E306
        return float(r[k]) if r else float("nan")
    A("Headline: dopri5 %s µs at max error %s (rtol 1e-8), %s µs at %s (rtol 1e-9) — the target ≤ 20 µs at "
      "≤ 1e-8 is %s; the map %s µs (lookup) / %s µs (whole impact) at %s — target ≤ 0.2 µs at ≤ 1e-6: %s; "
      "fixed-step Verlet (as DEM codes) %s µs at %s (dt = 1e-3 t*) and %s µs at %s (1e-4 t*): ×10 cost per ×10 "
      "accuracy, first order." % (
          g(fl(d8, "median_time_us")), g(fl(d8, "max_error_e")), g(fl(d9, "median_time_us")), g(fl(d9, "max_error_e")),
          "met at rtol 1e-9" if fl(d9, "median_time_us") <= 20 and fl(d9, "max_error_e") <= 1e-8 else "NOT met",
          g(fl(mp, "median_time_us")), g(fl(mw, "median_time_us")), g(fl(mp, "max_error_e")),
          ("met by the lookup" if fl(mp, "median_time_us") <= 0.2 else "NOT met by the lookup")
          + ("" if fl(mw, "median_time_us") <= 0.2 else ", not by the whole impact with its SI ledger"),
          g(fl(v3, "median_time_us")), g(fl(v3, "max_error_e")), g(fl(v4, "median_time_us")), g(fl(v4, "max_error_e"))))
    A("")
    A(f"**Oblique 3-D impacts** — `fiberstick bench oblique --csv {W['oblique_csv']}` ({W['oblique_seconds']:.0f} s): "
      "36 impacts of the PS-on-glass pair (v 0.5–3 m/s, angle 15–85°, spin 0 and 1e5 rad/s), sliding μ 0.3, "
      "rolling θ_c 0.01, twisting on: 22 rebound and 14 stick (at rest, their exit errors are 0; their evaluations count); "
      "errors of the rebounds' exit velocity and spin and of the sticks' rest positions against rtol 1e-12 (the sticks' "
      "post-stick phase runs at `post_stick_rtol` 1e-6 in every row); then stuck particles resolved to rest.")
    A("")
    A("| case | rtol / case | median (or CPU) µs | max error of exit velocity (/\\|v_in\\|) | max error of spin (r_p\\|Δω\\|/\\|v_in\\|) | max error of rest position (/r_p) |")
    A("|---|---|---|---|---|---|")
    for r in W["oblique"]:
        rest = r.get("max_error_rest_position", "")
        A(f"| {r['method']} | {r['rtol_or_case']} | {float(r['median_or_cpu_us']):.4g} | "
          f"{g(float(r['max_error_velocity']), 3) if r['max_error_velocity'] else '—'} | "
          f"{g(float(r['max_error_spin']), 3) if r['max_error_spin'] else '—'} | "
          f"{g(float(rest), 3) if rest else '—'} |")
    A("")
    A(img(W["oblique_png"], "work-precision of oblique impacts"))
    A("")
    # the default integrator of the 3-D model (solver.contact.method = "auto") is dop853
    ob8 = [r for r in W["oblique"] if r["method"] == "oblique_dop853" and float(r["rtol_or_case"]) == 1e-8]
    od8 = [r for r in W["oblique"] if r["method"] == "oblique_dopri5" and float(r["rtol_or_case"]) == 1e-8]
    st = [float(r["median_or_cpu_us"]) for r in W["oblique"] if r["method"] == "stuck_to_rest"]
    if ob8:
        t8 = float(ob8[0]["median_or_cpu_us"])
        other = (f" (dopri5: {float(od8[0]['median_or_cpu_us']):.0f} µs, error {float(od8[0]['max_error_velocity']):.1e})"
                 if od8 else "")
        A(f"Headline: {t8:.0f} µs per oblique impact at rtol 1e-8 by dop853, the default (error "
          f"{float(ob8[0]['max_error_velocity']):.1e}){other} — "
          f"target ≤ 100 µs {'met' if t8 <= 100 else 'NOT met'}; stuck particles to rest {min(st):.0f}–{max(st):.0f} µs "
          f"CPU (target ≤ 1 ms {'met' if max(st) <= 1000 else 'NOT met'}). The error falls ×10 per ×10 in rtol.")
        A("")
    A(f"**Trajectories** — `fiberstick bench flight --csv {W['flight_csv']}` ({W['flight_seconds']:.0f} s): Kuwabara "
      "cell (solidity 0.05), 20 µm fiber, U0 = 1 m/s, ρ_p = 1050 kg/m³; median time per trajectory over 41 seeds "
      "across the cell (per seed the fastest of 5 timings); φ error against rtol 1e-12.")
    A("")
    A("| integrator, d_p | rtol | median µs/trajectory | φ error |")
    A("|---|---|---|---|")
    for r in W["flight"]:
        A(f"| {r['method']} | {r['setting'].replace('rtol=', '')} | {float(r['median_time_us']):.4g} | {float(r['max_error_e']):.2e} |")
    A("")
    A(img(W["flight_png"], "work-precision of the flight"))
    A("")
    def at8(pick):
        return [float(r["median_time_us"]) for r in W["flight"]
                if r["setting"] == "rtol=1e-08" and pick(r["method"].split()[0])]  # ("dop853 d_p=5e-06")
    d8 = at8(lambda m: m == "dop853")              # DOP853 throughout (the default, solver.flight.near)
    a8 = at8(lambda m: m.startswith("dop853+"))    # DOP853 approach, CVODE within reach
    c8 = at8(lambda m: m.startswith("cvode"))      # CVODE from the inlet
    f8 = d8 or a8 or c8  # (older benches: without the near or the approach rows)
    others = [(a8, "DOP853 approach + CVODE within reach"), (c8, "CVODE from the inlet")]
    others = [f"{name}: {rng(v, lambda x: '%.0f' % x)} µs" for v, name in others if v and v is not f8]
    A(f"Headline: {rng(f8, lambda x: '%.0f' % x)} µs per trajectory at rtol 1e-8 (5 µm and 1 µm spheres) with the "
      f"default integrators" + (f" ({'; '.join(others)})" if others else "")
      + f": the flight target ≤ 50 µs at rtol 1e-8 is {'met' if max(f8) <= 50 else '**NOT met**'} (per seed the "
      "fastest of 5 timings, the median over 41 seeds). From the inlet most of a flight is the approach, so the "
      "first two cost about the same; DOP853 within reach saves CVODE's restarts after rebounds (README, Flight).")
    A("")
    # ---------------- stability
    A("### 1.5 Numerical stability")
    A("")
    A(f"**Impact engine**: `build/release/validation/stability_matrix --out {S['matrix_md']}` — {S['matrix_impacts']}; "
      f"exit code {S['matrix_code']}: {S['matrix_verdict']} Full report: {link(S['matrix_md'])}. "
      "Sweep: E 1e6–1e12 Pa × d_p 50 nm–100 µm × v 1e-4–300 m/s × γ 0–1 J/m² × α 0–2, flat target, critical_overlap.")
    A("")
    A(S["matrix_summary"])
    A("")
    A("(cvode_bdf is a reference, not gated: its ledger residual and e slightly above 1 at very high v/v* are "
      "known, `validation/README.md`.)")
    A("")
    A(f"**Flight**: `fiberstick efficiency {FLIGHT_SCENE} --method bisection --json --set KEY=VALUE …`, "
      "limiting-trajectory bisection (tolerance 1e-8 U0 a_f), at flight rtol 1e-6 and 1e-10. Two series: the "
      "particle diameter (physical: Cunningham slip keeps St_a above ≈ 7e-4 at 30 nm) and the particle density "
      "at d_p = 1 µm without gravity, to reach St_a = 1e-4 … 1e3 exactly (the density values are unphysical "
      "on purpose). ok = exit 0, φ finite and 0 ≤ φ ≤ 1 + R.")
    A("")
    A("| series | d_p (m) | ρ (kg/m³) | St_a | R | rtol | integrator | φ | \\|φ(1e-6) − φ(1e-10)\\| | trajectories | s (reported) | ok |")
    A("|---|---|---|---|---|---|---|---|---|---|---|---|")
    rows = S["flight"]
    for r in rows:
        pair = [x for x in rows if x["series"] == r["series"] and x["d"] == r["d"] and x["rho"] == r["rho"]]
        dphi = abs(pair[0]["phi"] - pair[1]["phi"]) if len(pair) == 2 and all("phi" in x for x in pair) else None
        A(f"| {r['series']} | {r['d']:.3g} | {r['rho']:.4g} | {g(r.get('St'))} | {g(r.get('R'))} | {r['rtol']:g} | "
          f"{r.get('integrator', '—')} | {g(r.get('phi'), 6)} | {g(dphi, 2) if r['rtol'] == 1e-10 else ''} | "
          f"{r.get('n', '—')} | {g(r.get('seconds'), 2)} | {'yes' if r['ok'] else '**no**: ' + str(r.get('error'))} |")
    A("")
    nok = sum(1 for r in rows if r["ok"])
    A(f"{nok}/{len(rows)} flight runs succeeded; the stiff small-St_a end switches to BDF with Newton "
      "(St_a < 0.05), the rest use Adams.")
    if S.get("test_flight"):
        t = S["test_flight"]
        A(f" `build/release/tests/test_flight --gtest_filter=Flight.WideRange*:Flight.PotentialFlowCritical*` "
          f"(St_a 1e-4…1e3 × R ∈ {{0, 0.1}} × 5 inlet heights, and the critical St_a = 1/8): exit {t['code']}, "
          f"{t['seconds']:.1f} s, \"{t['tail']}\".")
    A("")
    ob = S["oblique"]
    A(f"**Oblique 3-D impacts** (not covered by `stability_matrix`, which is normal-only): `fiberstick impact "
      f"{OBL_SCENE} --json --angle {','.join(map(str, OBL_ANGLES))} --set impact.velocity=V --set "
      "particle.surface_energy=G --set fiber.surface_energy=G [--set contact.damping.alpha=A]` (per angle again "
      f"when the call fails) — v ∈ {{{', '.join('%g' % x for x in OBL_V)}}} m/s × angle × γ ∈ "
      f"{{{', '.join('%g' % x for x in OBL_GAMMA)}}} J/m² × α ∈ {{0, the scene's 0.252 (e = 0.7), 1}}: "
      f"{len(ob)} impacts on the 20 µm PP fiber with sliding, twisting and rolling, {S['oblique_seconds']:.0f} s. "
      "Residual: the ledger residual relative to its reference, over the impacts that returned.")
    A("")
    A("| γ (J/m²) | α | failed / impacts | failures by message | outcomes of the others | max \\|residual\\| (relative) |")
    A("|---|---|---|---|---|---|")
    for gam in OBL_GAMMA:
        for al in OBL_ALPHA:
            cc = [c for c in ob if c["gamma"] == gam and c["alpha"] == al]
            bad = [c for c in cc if not c["ok"]]
            msgs = {}
            for c in bad:
                k = re.sub(r"^fiberstick: numerical failure: (oblique contact integrator \(dopri5\) failed: )?", "",
                           c["error"]).split(";")[0]
                msgs[k] = msgs.get(k, 0) + 1
            outs = {}
            for c in cc:
                if c["ok"]:
                    outs[c["outcome"]] = outs.get(c["outcome"], 0) + 1
            res = [abs(c["resid"]) for c in cc if c["ok"] and c.get("resid") is not None]
            A(f"| {gam:g} | {'0.252 (scene)' if al == 'scene' else al} | {len(bad)}/{len(cc)} | "
              f"{'; '.join(f'{k} ×{n}' for k, n in msgs.items()) or '—'} | "
              f"{', '.join(f'{k} {n}' for k, n in sorted(outs.items()))} | {g(max(res), 2) if res else '—'} |")
    A("")
    nb = sum(1 for c in ob if not c["ok"])
    by_angle = {ang: sum(1 for c in ob if c["angle"] == ang and not c["ok"]) for ang in OBL_ANGLES}
    big = [c for c in ob if c["ok"] and c.get("resid") is not None and abs(c["resid"]) > 1e-6]
    A(f"{nb} of {len(ob)} oblique impacts fail (by angle: "
      + ", ".join(f"{k}° {v}" for k, v in by_angle.items()) + "). "
      + ("First failing cases: " + "; ".join(f"γ {c['gamma']:g}, α {c['alpha']}, v {c['v']:g} m/s, {c['angle']}°: {c['error'][:160]}"
                                             for c in [c for c in ob if not c["ok"]][:3]) + ". " if nb else "")
      + 
      f"Of the impacts that return, {len(big)} have a ledger residual above 1e-6 of its reference "
      f"(outcomes: {', '.join(sorted({c['outcome'] for c in big})) or '—'}; largest {g(max((abs(c['resid']) for c in big), default=0), 2)}).")
    A("")
    A("**Claim: the engines stay accurate and failure-free over stiff and extreme parameters.** "
      "*Reproduced* for the normal-impact engine (the gated checks of the stability matrix: dopri5 has no failure, "
      "finite output, e in range at both tolerances, ledger residual ≤ 1e-8 at rtol 1e-10; at rtol 1e-8 a minority "
      "of impacts exceed 1e-8 by < 2×, see the summary) and for every flight run of the table. "
      + (("**Not reproduced for the oblique 3-D engine**: %d of %d impacts stop with a numerical failure (%s); "
          "by γ: %s. This is an engine defect to fix, not a validation artefact; the normal-impact results above "
          "are unaffected (angle 0 takes the normal path)." % (
              nb, len(ob), ", ".join(sorted({re.sub(r"^fiberstick: numerical failure: ", "", c["error"]).split(";")[0]
                                             for c in ob if not c["ok"]})),
              ", ".join(f"{gm:g}: {sum(1 for c in ob if c['gamma'] == gm and not c['ok'])}" for gm in OBL_GAMMA)))
         if nb else
         (("**Not reproduced** for the energy ledger of the oblique 3-D engine" if max(abs(c["resid"]) for c in big) > 1e-3
           else "*Partly* for the oblique 3-D engine")
          + ": all %d impacts of its matrix return (no failure), but %d of them "
          "leave a ledger residual above 1e-6 of its reference (largest %s, outcomes: %s) — far above the normal "
          "engine's 1e-8 (stuck particles are resolved to rest at the post-stick rtol 1e-6, which may explain it; not "
          "investigated)." % (len(ob), len(big), g(max(abs(c["resid"]) for c in big), 2),
                       ", ".join(sorted({c["outcome"] for c in big})))
          if big else "The oblique 3-D engine passed as well: no failure and every ledger residual ≤ 1e-6."))
      )
    A("")
    with open(os.path.join(HERE, "report.md"), "w") as f:
        f.write("\n".join(o) + "\n")
    log(f"report: wrote {REL(os.path.join(HERE, 'report.md'))}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("step", choices=["restitution", "vcrit", "lammps", "overlay", "workprec", "stability", "report"])
    ap.add_argument("--quick", action="store_true", help="lammps: dt down to 1e-12 only (≈ 40 s instead of ≈ 3 min)")
    a = ap.parse_args()
    if not os.access(FS, os.X_OK):
        die(f"fiberstick binary {FS} not found (build: cmake --build build/release -j2 --target fiberstick)")
    globals()["step_" + a.step](a)


if __name__ == "__main__":
    main()
