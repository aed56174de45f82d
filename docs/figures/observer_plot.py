#!/usr/bin/env python3
"""Draws docs/figures/observer.svg: mpc-setpoint flown with a 20 % heavier plant (plant.mass =
1.2 kg against the controllers' 1 kg), with and without the E-SSPC's disturbance observer
(mpc.disturbance_model), on one plot of z(t) and one of the position error.

Usage: python3 docs/figures/observer_plot.py [path/to/quadtrack]  (default build/app/quadtrack)
Standard library only: the two runs are headless quadtrack runs, the SVG is written by hand.
"""
import csv
import io
import math
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
EXE = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "build", "app", "quadtrack")
OUT = os.path.join(ROOT, "docs", "figures", "observer.svg")
COMMON = ["--headless", "--scenario", "mpc-setpoint", "--set", "duration=30",
          "--set", "plant.mass=1.2", "--set", "log_interval=0.05", "--csv", "-"]
RUNS = [("disturbance_model = none", "none", "#d62728"),
        ("disturbance_model = input_step", "input_step", "#1f77b4")]


def run(model):
    out = subprocess.run([EXE] + COMMON + ["--set", "mpc.disturbance_model=" + model],
                         check=True, capture_output=True, text=True).stdout
    rows = list(csv.DictReader(io.StringIO(out)))
    return [{k: float(v) for k, v in r.items()} for r in rows]


def panel(x0, y0, w, h, t_max, y_lo, y_hi, series, title, ylabel, ticks):
    """One chart: axes, grid, ticks, and each series (list of (t, y), colour, dash)."""
    def px(t):
        return x0 + w * t / t_max

    def py(y):
        return y0 + h * (1 - (y - y_lo) / (y_hi - y_lo))

    s = [f'<rect x="{x0}" y="{y0}" width="{w}" height="{h}" fill="white" stroke="#444"/>']
    for t in range(0, int(t_max) + 1, 5):
        s.append(f'<line x1="{px(t):.1f}" y1="{y0}" x2="{px(t):.1f}" y2="{y0 + h}" '
                 'stroke="#e5e5e5"/>')
        s.append(f'<text x="{px(t):.1f}" y="{y0 + h + 16}" text-anchor="middle">{t}</text>')
    for v in ticks:
        s.append(f'<line x1="{x0}" y1="{py(v):.1f}" x2="{x0 + w}" y2="{py(v):.1f}" '
                 'stroke="#e5e5e5"/>')
        s.append(f'<text x="{x0 - 6}" y="{py(v) + 4:.1f}" text-anchor="end">{v:g}</text>')
    for pts, colour, dash in series:
        d = " ".join(f"{px(t):.1f},{py(min(max(y, y_lo), y_hi)):.1f}" for t, y in pts)
        extra = f' stroke-dasharray="{dash}"' if dash else ""
        s.append(f'<polyline points="{d}" fill="none" stroke="{colour}" stroke-width="1.8"'
                 f'{extra}/>')
    s.append(f'<text x="{x0 + w / 2}" y="{y0 - 8}" text-anchor="middle" '
             f'font-weight="bold">{title}</text>')
    s.append(f'<text x="{x0 - 44}" y="{y0 + h / 2}" text-anchor="middle" '
             f'transform="rotate(-90 {x0 - 44} {y0 + h / 2})">{ylabel}</text>')
    s.append(f'<text x="{x0 + w / 2}" y="{y0 + h + 34}" text-anchor="middle">t [s]</text>')
    return s


def main():
    data = [(label, run(model), colour) for label, model, colour in RUNS]
    t_max = data[0][1][-1]["t"]
    ref = [(r["t"], r["z_ref"]) for r in data[0][1]]
    z = [([(r["t"], r["z"]) for r in rows], c, None) for _, rows, c in data]
    err = [([(r["t"], math.sqrt((r["x"] - r["x_ref"]) ** 2 + (r["y"] - r["y_ref"]) ** 2 +
                                 (r["z"] - r["z_ref"]) ** 2)) for r in rows], c, None)
           for _, rows, c in data]
    W, H = 900, 400
    s = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" '
         f'viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="12">',
         f'<rect width="{W}" height="{H}" fill="white"/>']
    s += panel(70, 60, 340, 250, t_max, 0, 11, [(ref, "#555", "6,4")] + z,
               "height z", "z [m]", [0, 2, 4, 6, 8, 10])
    s += panel(520, 60, 340, 250, t_max, 0, 1.0, err,
               "position error |p - p_ref| (clipped at 1 m)", "error [m]",
               [0, 0.2, 0.4, 0.6, 0.8, 1.0])
    # Legend, with each run's steady error (mean over the last 10 % of the run).
    y = 375
    items = [("reference", "#555", "6,4")] + [
        (f"{label.split(' = ')[1]}: final z error {rows[-1]['z'] - rows[-1]['z_ref']:+.3g} m", c, None)
        for label, rows, c in data]
    for x, (label, colour, dash) in zip([70, 190, 520], items):
        extra = f' stroke-dasharray="{dash}"' if dash else ""
        s.append(f'<line x1="{x}" y1="{y}" x2="{x + 28}" y2="{y}" stroke="{colour}" '
                 f'stroke-width="2"{extra}/>')
        s.append(f'<text x="{x + 34}" y="{y + 4}">{label}</text>')
    s.append('<text x="70" y="22" font-size="14">mpc-setpoint with plant.mass = 1.2 kg '
             '(the controllers assume 1 kg): mpc.disturbance_model</text>')
    s.append("</svg>")
    with open(OUT + ".tmp", "w") as f:
        f.write("\n".join(s) + "\n")
    os.replace(OUT + ".tmp", OUT)
    print("wrote", OUT)


if __name__ == "__main__":
    main()
