#!/usr/bin/python3
"""Work-precision figure of the contact integrators: time per impact against error.

    /usr/bin/python3 validation/plot_work_precision.py wp.csv --out validation/out/work_precision.png

The CSV has one row per method x setting, with the header
    method,setting,median_time_us,max_error_e,max_error_vc,points
(method e.g. dopri5, cvode_bdf, map, verlet; setting e.g. rtol=1e-8 or dt=0.01). Each method is
one line with markers through its settings (in order of cost), each point labelled with its
setting; x = median time per impact in microseconds, y = max error of e over the `points`
impacts (or of v_c with --error vc), both logarithmic. Rows with an error of exactly 0 (below
what the reference resolves) are drawn at the bottom edge as open markers; rows with a missing
or non-finite value are skipped with a warning.
Needs Debian's python3-matplotlib (scripts/install-deps --with-plots); the python3 on PATH may
lack it, hence the shebang.
"""
import argparse
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

COLUMNS = ("method", "setting", "median_time_us", "max_error_e", "max_error_vc", "points")
MARKERS = "os^Dv<>pPX*h"


def read_rows(path, error_column):
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            sys.exit(f"{path}: missing column(s) {', '.join(missing)}; expected header {','.join(COLUMNS)}")
        rows = []
        for line, r in enumerate(reader, start=2):
            try:
                t = float(r["median_time_us"])
                err = float(r[error_column])
            except (TypeError, ValueError):
                print(f"warning: {path}:{line}: skipped, non-numeric time or error: {r}", file=sys.stderr)
                continue
            if not (math.isfinite(t) and t > 0 and math.isfinite(err) and err >= 0):
                print(f"warning: {path}:{line}: skipped, time must be > 0 and error >= 0: {r}", file=sys.stderr)
                continue
            pts = r["points"].strip() if r["points"] else ""
            rows.append({"method": r["method"].strip(), "setting": r["setting"].strip(), "time": t,
                         "error": err, "points": pts})
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", help="work-precision CSV (header: " + ",".join(COLUMNS) + ")")
    ap.add_argument("--out", default="validation/out/work_precision.png", help="output image (png, pdf, svg)")
    ap.add_argument("--error", choices=("e", "vc"), default="e",
                    help="error on the y axis: max error of e (default) or of the critical velocity")
    ap.add_argument("--title", default=None)
    a = ap.parse_args()

    column = "max_error_e" if a.error == "e" else "max_error_vc"
    rows = read_rows(a.csv, column)
    if not rows:
        sys.exit(f"{a.csv}: no plottable rows")

    methods = []
    for r in rows:
        if r["method"] not in methods:
            methods.append(r["method"])
    positive = [r["error"] for r in rows if r["error"] > 0]
    floor = min(positive) / 10 if positive else 1e-16  # where exact zeros are drawn

    fig, ax = plt.subplots(figsize=(7.2, 5.0))
    for k, m in enumerate(methods):
        mr = sorted((r for r in rows if r["method"] == m), key=lambda r: r["time"])
        pts = sorted({r["points"] for r in mr if r["points"]})
        label = m if not pts else f"{m} ({'/'.join(pts)} impacts)"
        xs = [r["time"] for r in mr]
        ys = [r["error"] if r["error"] > 0 else floor for r in mr]
        marker = MARKERS[k % len(MARKERS)]
        (line,) = ax.plot(xs, ys, marker=marker, linestyle="-", markersize=6, label=label)
        zero = [(x, y) for x, y, r in zip(xs, ys, mr) if r["error"] == 0]
        if zero:  # an open marker of the same colour on top
            ax.plot([z[0] for z in zero], [z[1] for z in zero], marker=marker, linestyle="none", markersize=6,
                    markerfacecolor="white", markeredgecolor=line.get_color())
        for x, y, r in zip(xs, ys, mr):
            text = r["setting"] + (" (err 0)" if r["error"] == 0 else "")
            ax.annotate(text, (x, y), textcoords="offset points", xytext=(5, 4), fontsize=7,
                        color=line.get_color())

    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("median time per impact (µs)")
    ax.set_ylabel("max error of e" if a.error == "e" else "max error of $v_c$")
    ax.set_title(a.title or "Work-precision of the normal contact integrators")
    ax.grid(True, which="major", alpha=0.5)
    ax.grid(True, which="minor", alpha=0.15)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out_dir = os.path.dirname(a.out)
    if out_dir:
        os.makedirs(out_dir, exist_ok=True)
    fig.savefig(a.out, dpi=150)
    print(f"wrote {a.out} ({len(rows)} points, {len(methods)} methods)")


if __name__ == "__main__":
    main()
