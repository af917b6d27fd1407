#!/usr/bin/python3
"""Work against error of the oblique contact integration on the default scene's fiber.

126 impacts (speeds 0.1-2.5 m/s, angles 5-80 deg, three spins at touch) at contact rtol 1e-6, 1e-8
and 1e-10, with the event states from a full step (the default) and from the dense output
(solver.contact.event_state), against rtol 1e-12 (post_stick_rtol 1e-12, atol 1e-16): the
rebounds' exit velocity and spin (|dv| / v_in and r_p |dw| / v_in) and the sticks' rest positions
(/ r_p), with the right-hand side evaluations per impact; then the sticks farthest from the
reference at rtol 1e-8, and the sticks' errors at post_stick_rtol 1e-7. Usage: fiber_work_precision.py [path/to/fiberstick] (about 2 s).
"""
import itertools
import json
import math
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
EXE = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, 'build', 'release', 'app', 'fiberstick')
SCENE = os.path.join(ROOT, 'scenes', 'default.toml')
ANGLES = [5, 20, 35, 50, 65, 80]
SPEEDS = [0.1, 0.2, 0.4, 0.7, 1.0, 1.5, 2.5]
SPINS = ['0,0,0', '0,3e5,0', '1e5,-2e5,5e4']  # rad/s at touch
RP = 1.5e-6  # the default scene's particle radius, m


def run(rtol, event_state, extra=()):
    out = {}
    for v, spin in itertools.product(SPEEDS, SPINS):
        args = [EXE, 'impact', SCENE, '--json', '--angle', ','.join(map(str, ANGLES)), '--set', f'impact.velocity={v}',
                '--set', f'impact.spin=[{spin}]', '--set', f'solver.contact.rtol={rtol}',
                '--set', f'solver.contact.event_state="{event_state}"']
        if rtol < 1e-10:
            args += ['--set', 'solver.contact.post_stick_rtol=1e-12', '--set', 'solver.contact.atol=1e-16']
        for kv in extra:
            args += ['--set', kv]
        r = subprocess.run(args, capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f'fiber_work_precision.py: {" ".join(args)} failed: {r.stderr[:400]}')
        for angle, x in zip(ANGLES, json.loads(r.stdout)):
            out[(v, spin, angle)] = x
    return out


def quantile(a, f):
    return a[min(len(a) - 1, int(f * len(a)))] if a else float('nan')


ref = run(1e-12, 'full_step')
print('rtol   event_state   evals/impact | rebounds: median    p90    max |   sticks: median    p90    max | outcome differs')
for rtol in [1e-6, 1e-8, 1e-10]:
    for es in ['full_step', 'dense_output']:
        res = run(rtol, es)
        evals = sum(x['solver']['rhs_evals'] for x in res.values()) / len(res)
        rebounds, sticks, differ = [], [], 0
        for k, x in res.items():
            y = ref[k]
            if x['outcome'] != y['outcome']:
                differ += 1
                continue
            if x['outcome'] == 'rebound':
                rebounds.append(max(math.dist(x['exit_velocity'], y['exit_velocity']),
                                    RP * math.dist(x['exit_spin'], y['exit_spin'])) / k[0])
            else:
                sticks.append(math.dist(x['rest_position'], y['rest_position']) / RP)
        rebounds.sort(), sticks.sort()
        print(f'{rtol:<6g} {es:13s} {evals:12.1f} | {len(rebounds):3d} {quantile(rebounds, 0.5):9.2e} {quantile(rebounds, 0.9):8.2e}'
              f' {rebounds[-1]:8.2e} | {len(sticks):3d} {quantile(sticks, 0.5):9.2e} {quantile(sticks, 0.9):8.2e}'
              f' {sticks[-1]:8.2e} | {differ}')
res = run(1e-8, 'full_step')
worst = sorted(((math.dist(x['rest_position'], ref[k]['rest_position']) / RP, k) for k, x in res.items()
                if x['outcome'] != 'rebound'), reverse=True)[:4]
print('sticks farthest from the reference at rtol 1e-8 (post_stick_rtol 1e-6): error / r_p, (v, spin, angle), roll, reference roll')
for e, k in worst:
    print(f'  {e:.2e} {k} {res[k]["roll_angle"]:.6f} {ref[k]["roll_angle"]:.6f}')
res7 = run(1e-8, 'full_step', ['solver.contact.post_stick_rtol=1e-7'])
errs = sorted(math.dist(x['rest_position'], ref[k]['rest_position']) / RP for k, x in res7.items() if x['outcome'] != 'rebound')
evals7 = sum(x['solver']['rhs_evals'] for x in res7.values()) / len(res7)
print(f'rtol 1e-8, post_stick_rtol 1e-7: {evals7:.1f} evaluations per impact; sticks: median {quantile(errs, 0.5):.2e}'
      f' p90 {quantile(errs, 0.9):.2e} max {errs[-1]:.2e}')
