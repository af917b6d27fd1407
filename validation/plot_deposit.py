#!/usr/bin/python3
"""Pictures of a deposit written by `fiberstick run`: PNGs of the deposit seen along the fiber axis,
seen from upstream, and the angular distribution of the deposited particles.

    fiberstick run --out /tmp/run
    /usr/bin/python3 validation/plot_deposit.py /tmp/run                 # PNGs next to the outputs
    /usr/bin/python3 validation/plot_deposit.py /tmp/run --out /tmp/pics --dpi 200

Reads DIR/deposit.csv (id,x,y,z,radius,parent,dendrite,capture_order,position_angle,contacts; SI,
angle in rad) and DIR/summary.json (counts, phi/h/eta, Stokes and adhesion numbers, the deposit
statistics with its 18-bin angle histogram, the pattern; fiber_radius and segment_length, else
taken from DIR/deposit.vtp). Writes deposit_axial.png, deposit_upstream.png and
angular_distribution.png. Geometry as in src/deposit/README.md: fiber axis = z, gas along +x
(upstream is x < 0), position angle phi = atan2(|y|, -x) from the upstream stagnation line,
fiber segment z in [0, L) (periodic). Particles are coloured by dendrite (a palette cycling in
the order of the roots' capture, like the SVG pictures).
Needs Debian's python3-matplotlib (scripts/install-deps --with-plots); the python3 on PATH may
lack it, hence the shebang.
"""
import argparse
import csv
import json
import math
import os
import re
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

UM = 1e6
PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
           "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"]
COLUMNS = ("id", "x", "y", "z", "radius", "parent", "dendrite", "capture_order", "position_angle")


def read_deposit(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if rows and any(c not in rows[0] for c in COLUMNS):
        sys.exit(f"{path}: expected the columns {','.join(COLUMNS)},contacts (fiberstick run's deposit.csv)")
    out = []
    for i, r in enumerate(rows, start=2):
        try:
            out.append({"id": int(r["id"]), "x": float(r["x"]), "y": float(r["y"]), "z": float(r["z"]),
                        "radius": float(r["radius"]), "parent": int(r["parent"]), "dendrite": int(r["dendrite"]),
                        "angle": float(r["position_angle"])})
        except (TypeError, ValueError) as e:
            sys.exit(f"{path}:{i}: bad row ({e})")
    return out


def vtp_field(path, name):
    try:
        with open(path) as f:
            text = f.read(4096)
    except OSError:
        return None
    m = re.search(r'Name="%s"[^>]*>\s*([-+0-9.eE]+)' % re.escape(name), text)
    return float(m.group(1)) if m else None


def geometry(summary, run_dir, particles):
    rf = summary.get("fiber_radius") or vtp_field(os.path.join(run_dir, "deposit.vtp"), "fiber_radius")
    length = summary.get("segment_length") or vtp_field(os.path.join(run_dir, "deposit.vtp"), "segment_length")
    if rf is None:  # roots touch the fiber
        roots = [math.hypot(p["x"], p["y"]) - p["radius"] for p in particles if p["parent"] == -1]
        rf = min(roots) if roots else 10e-6
    if length is None:
        length = max([p["z"] + p["radius"] for p in particles] or [rf])
    return rf, length


def colours(particles):
    order = {}
    for p in sorted(particles, key=lambda p: p["id"]):
        if p["parent"] == -1 and p["dendrite"] not in order:
            order[p["dendrite"]] = len(order)
    return [PALETTE[order.get(p["dendrite"], 0) % len(PALETTE)] for p in particles]


def fmt_interval(summary, key):
    v = summary.get(key) or {}
    ci = v.get("ci95") or [float("nan")] * 2
    return f"{v.get('value', float('nan')):.3g} [{ci[0]:.3g}, {ci[1]:.3g}]"


def caption(summary):
    c = summary.get("counts", {})
    return (f"Stk = {summary.get('stokes_diameter', float('nan')):.3g}, Ad = {summary.get('adhesion_parameter', float('nan')):.3g}, "
            f"R = {summary.get('interception', float('nan')):.3g};  {c.get('captured', '?')} captured of {c.get('injected', '?')}"
            f"\neta = {fmt_interval(summary, 'eta')};  pattern {summary.get('pattern', '?')}"
            + ("  (INTERRUPTED)" if summary.get("interrupted") else ""))


def circles(ax, centres, radii, cols, zorder=2):
    patches = [Circle(c, r) for c, r in zip(centres, radii)]
    ax.add_collection(PatchCollection(patches, facecolors=cols, edgecolors="black", linewidths=0.2, zorder=zorder))


def axial(particles, summary, rf, out, dpi):
    fig, ax = plt.subplots(figsize=(7, 6))
    ax.add_patch(Circle((0, 0), rf * UM, facecolor="#d9d9d9", edgecolor="black", linewidth=0.8, zorder=1))
    cols = colours(particles)
    order = sorted(range(len(particles)), key=lambda i: particles[i]["z"])  # depth: larger z drawn on top
    circles(ax, [(particles[i]["x"] * UM, particles[i]["y"] * UM) for i in order],
            [particles[i]["radius"] * UM for i in order], [cols[i] for i in order])
    reach = max([math.hypot(p["x"], p["y"]) + p["radius"] for p in particles] + [rf]) * UM * 1.1
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect("equal")
    ax.annotate("", xy=(-0.55 * reach, 0.9 * reach), xytext=(-0.95 * reach, 0.9 * reach),
                arrowprops={"arrowstyle": "->", "linewidth": 1.5})
    ax.text(-0.75 * reach, 0.93 * reach, "gas flow", ha="center", va="bottom")
    ax.set_xlabel("x (µm), along the flow")
    ax.set_ylabel("y (µm)")
    ax.set_title("deposit seen along the fiber axis\n" + caption(summary), fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=dpi)
    plt.close(fig)


def upstream(particles, summary, rf, length, out, dpi):
    # Looking downstream (along +x) with z up, +y points to the left.
    fig, ax = plt.subplots(figsize=(6, 7))
    half = max([abs(p["y"]) + p["radius"] for p in particles] + [rf]) * UM * 1.15
    ax.add_patch(Rectangle((-rf * UM, 0), 2 * rf * UM, length * UM, facecolor="#d9d9d9", edgecolor="none", zorder=1))
    for z in (0.0, length * UM):
        ax.axhline(z, color="black", linestyle="--", linewidth=0.6, zorder=1)
    cols = colours(particles)
    order = sorted(range(len(particles)), key=lambda i: -particles[i]["x"])  # nearer (smaller x) on top
    circles(ax, [(particles[i]["y"] * UM, particles[i]["z"] * UM) for i in order],
            [particles[i]["radius"] * UM for i in order], [cols[i] for i in order])
    ax.set_xlim(half, -half)  # +y to the left
    pad = 0.05 * length * UM
    ax.set_ylim(-pad, length * UM + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("y (µm; +y to the left, seen from upstream)")
    ax.set_ylabel("z (µm), along the fiber (periodic segment)")
    ax.set_title("deposit seen from upstream\n" + caption(summary), fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=dpi)
    plt.close(fig)


def angular(particles, summary, out, dpi):
    stats = summary.get("deposit", {})
    hist = stats.get("angle_histogram")
    bins = len(hist) if hist else 18
    if not hist:  # recount from the CSV (bins of 180/18 degrees, the last closed)
        hist = [0] * bins
        for p in particles:
            hist[min(bins - 1, max(0, int(math.floor(p["angle"] / math.pi * bins))))] += 1
    width = 180.0 / bins
    total = sum(hist)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for lo, hi, colour in ((0, 60, "#e8f0fb"), (60, 120, "#f4f4f4"), (120, 180, "#fbeee8")):
        ax.axvspan(lo, hi, color=colour, zorder=0)
    ax.bar([width * (i + 0.5) for i in range(bins)], [h / total if total else 0 for h in hist], width=0.9 * width,
           color="#1f77b4", edgecolor="black", linewidth=0.4, zorder=2)
    ax.set_xlim(0, 180)
    ax.set_xticks(range(0, 181, 30))
    ax.set_xlabel("position angle φ from the upstream stagnation line (degrees)")
    ax.set_ylabel(f"fraction of the {total} deposited particles")
    fr = [stats.get(k) for k in ("front_fraction", "side_fraction", "rear_fraction")]
    if all(v is not None for v in fr):
        top = ax.get_ylim()[1]
        for x, name, v in ((30, "front", fr[0]), (90, "sides", fr[1]), (150, "rear", fr[2])):
            ax.text(x, 0.95 * top, f"{name} {100 * v:.1f}%", ha="center", va="top")
    ax.set_title("angular distribution of the deposit\n" + caption(summary), fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=dpi)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", help="the --out folder of `fiberstick run` (deposit.csv, summary.json)")
    ap.add_argument("--out", help="folder for the PNGs (default: run_dir)")
    ap.add_argument("--dpi", type=int, default=150)
    a = ap.parse_args()
    dep_path = os.path.join(a.run_dir, "deposit.csv")
    sum_path = os.path.join(a.run_dir, "summary.json")
    for p in (dep_path, sum_path):
        if not os.path.isfile(p):
            sys.exit(f"{p}: not found (give the --out folder of `fiberstick run`)")
    particles = read_deposit(dep_path)
    with open(sum_path) as f:
        summary = json.load(f)
    rf, length = geometry(summary, a.run_dir, particles)
    out_dir = a.out or a.run_dir
    os.makedirs(out_dir, exist_ok=True)
    written = []
    for name, draw in (("deposit_axial.png", lambda o: axial(particles, summary, rf, o, a.dpi)),
                       ("deposit_upstream.png", lambda o: upstream(particles, summary, rf, length, o, a.dpi)),
                       ("angular_distribution.png", lambda o: angular(particles, summary, o, a.dpi))):
        path = os.path.join(out_dir, name)
        draw(path)
        written.append(path)
    print(f"{len(particles)} deposited particles; wrote " + ", ".join(written))


if __name__ == "__main__":
    main()
