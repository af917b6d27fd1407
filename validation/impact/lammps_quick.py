#!/usr/bin/python3
"""One small LAMMPS run of the validation/peers/lammps pair, for the test suite
(tests/test_validation_impact.cpp): the same input as validation/peers/lammps/run (its own
lammps_input(), imported from that script), one time step, a few speeds, --phases onset phases.
Prints JSON: {"lmp": path, "dt": dt, "alpha": a, "vc_exact": m/s, "results": [{"v", "e": [per phase],
"e_exact"}], "seconds": wall}. Exit 3 when lmp is not installed (the test then skips), 1 on failure.

    validation/impact/lammps_quick.py --dt 1e-12 --velocities 0.5,1,2 [--alpha 0.1] [--phases 4]
"""
import argparse
import importlib.machinery
import importlib.util
import json
import os
import shutil
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
PEER = os.path.join(HERE, "..", "peers", "lammps", "run")


def load_peer():
    loader = importlib.machinery.SourceFileLoader("lammps_peer_run", PEER)
    spec = importlib.util.spec_from_loader("lammps_peer_run", loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dt", type=float, default=1e-12)
    ap.add_argument("--velocities", default="0.5,1,2")
    ap.add_argument("--alpha", type=float, default=0.0)
    ap.add_argument("--phases", type=int, default=4)
    a = ap.parse_args()
    lmp = shutil.which(os.environ.get("LMP", "lmp"))
    if not lmp:
        print(json.dumps({"lmp": None, "message": "lmp (LAMMPS) is not installed"}))
        sys.exit(3)
    peer = load_peer()
    sc = peer.scales()
    vels = [float(x) for x in a.velocities.split(",")]
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="fs-lmp-quick-") as wd:
        out, _ = peer.run_lammps(lmp, wd, sc, a.dt, vels, a.phases, a.alpha)
    res = []
    for v in vels:
        rec = out.get(v)
        if not rec or len(rec["e"]) != a.phases or not all(rec["sep"]):
            print(json.dumps({"lmp": lmp, "message": f"LAMMPS run at v = {v} did not separate"}))
            sys.exit(1)
        res.append({"v": v, "e": rec["e"], "e_exact": peer.e_exact(v, sc["vc"]) if a.alpha == 0 else None})
    print(json.dumps({"lmp": lmp, "dt": a.dt, "alpha": a.alpha, "vc_exact": sc["vc"], "results": res,
                      "seconds": time.perf_counter() - t0}))


if __name__ == "__main__":
    main()
