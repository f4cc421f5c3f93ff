#!/usr/bin/env python3
"""Seed 001's study: the same automatic bus accelerating from rest at 100 % and at 50 %
accelerator, side by side — gear, engine speed, vehicle speed and acceleration over time,
every shift marked (its start, from summary.json's `shifts.per_shift`).

Usage (the two runs of the README's command pair):
    python3 docs/plot_shift_study.py drivelab-out/at6-wot-100 drivelab-out/at6-wot-50 docs/seed001-shift-study.png
Needs matplotlib (pip install matplotlib); used for the README figure only.
"""
import csv
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

runs, out = sys.argv[1:-1], sys.argv[-1]
fig, ax = plt.subplots(4, 1, figsize=(11, 9), sharex=True)
for k, run in enumerate(runs):
    rows = list(csv.DictReader(open(f"{run}/timeseries.csv")))
    col = lambda n: [float(r[n]) for r in rows]
    s = json.load(open(f"{run}/summary.json"))
    pedal = s["wot"]["pedal_pct"]
    sh = s["shifts"]
    label = (f"{pedal:.0f} % pedal: upshifts at {sh['mean_upshift_rpm']:.0f} rpm mean, "
             f"peak jerk {sh['max_jerk_mps3']:.1f} m/s³, {sh['friction_energy_j'] / 1000:.0f} kJ in the elements")
    t = col("time_s")
    c = f"C{k}"
    ax[0].step(t, col("Gearbox_Gear_1"), c, lw=1.2, where="post", label=label)
    ax[1].plot(t, col("Engine_Speed_rpm"), c, lw=1)
    ax[2].plot(t, col("Vehicle_Speed_kmh"), c, lw=1)
    ax[3].plot(t, col("Vehicle_Accel_mps2"), c, lw=0.8)
    for e in sh["per_shift"]:
        for a in ax:
            a.axvline(e["start_s"], color=c, lw=0.6, ls="-" if e["up"] else "--", alpha=0.5)
ax[0].set_ylabel("gear")
ax[0].legend(loc="lower right", fontsize=9)
ax[1].set_ylabel("engine rpm")
ax[2].set_ylabel("speed km/h")
ax[3].set_ylabel("accel m/s²")
ax[-1].set_xlabel("time s (lines: shift starts)")
fig.suptitle("city-bus-at6 from rest: 100 % vs 50 % accelerator (seed 001 §3)")
fig.tight_layout()
fig.savefig(out, dpi=90)
