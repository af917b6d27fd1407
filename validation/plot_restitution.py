#!/usr/bin/python3
"""Plot e(v) from `fiberstick restitution --csv` files, with the undamped closed form.

    build/release/app/fiberstick restitution scenes/polystyrene_on_glass.toml --vmin 0.05 --vmax 100 --points 200 --csv /tmp/e.csv
    python3 validation/plot_restitution.py /tmp/e.csv --vc 0.2630650116 --out validation/out/restitution.png

--vc (m/s, optional) draws the undamped JKR closed form e = sqrt(1 - (v_c/v)^2) for comparison
(contact.md section 5); take it from `fiberstick vcrit SCENE --set contact.damping.alpha=0`.
Needs Debian's python3-matplotlib (scripts/install-deps --with-plots).
"""
import argparse
import csv
import math
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", nargs="+", help="CSV files written by fiberstick restitution --csv")
    ap.add_argument("--vc", type=float, help="undamped critical velocity for the closed-form curve, m/s")
    ap.add_argument("--out", default="validation/out/restitution.png")
    a = ap.parse_args()

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    vmin, vmax = math.inf, 0.0
    for path in a.csv:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        v = [float(r["velocity"]) for r in rows]
        e = [float(r["restitution"]) for r in rows]
        vmin, vmax = min(vmin, min(v)), max(vmax, max(v))
        ax.semilogx(v, e, ".-", ms=3, lw=1, label=os.path.basename(path))
    if a.vc:
        n = 400
        vs = [a.vc * (1 + 1e-6) * (vmax / a.vc) ** (i / (n - 1)) for i in range(n)]
        ax.semilogx(vs, [math.sqrt(1 - (a.vc / x) ** 2) for x in vs], "k--", lw=0.8,
                    label=r"undamped closed form $\sqrt{1-(v_c/v)^2}$")
    ax.set_xlabel("approach speed v (m/s)")
    ax.set_ylabel("normal restitution e")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    os.makedirs(os.path.dirname(a.out) or ".", exist_ok=True)
    fig.tight_layout()
    fig.savefig(a.out, dpi=130)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
