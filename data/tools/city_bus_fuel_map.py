#!/usr/bin/env python3
"""Derive the city-bus fuel map from the VECTO generic 12 t delivery truck engine map.

Seed 003 App. C.1 publishes the city bus fuel map as all zeros. drivelab's preset uses the
7.7 l engine map of the VECTO generic 12 t delivery truck (EUPL, data/vecto-source/), which is
scattered in torque per speed row, resampled onto a rectilinear grid and scaled to the bus
engine:

* grid: the VECTO speed rows (600..2700 rpm) x torques -100, 0, 100, ..., 900 N m;
  below the row's drag point fuel is 0 (fuel cut); between points linear; above the row's
  full-load point the last segment is extended linearly (outside full load, never used while
  the engine obeys its full-load curve, but needed for a rectilinear grid);
* scale: torque and fuel flow both x k = 1161 / 899 (bus peak torque over VECTO peak torque),
  which keeps the brake-specific fuel consumption of each operating point at the same relative
  load and speed.

Run: python3 data/tools/city_bus_fuel_map.py  (prints the TOML [engine.fuel_map] table).
"""
import csv
import pathlib

SRC = pathlib.Path(__file__).resolve().parent.parent / "vecto-source" / "generic-12t-delivery-truck.vmap"
K = 1161.0 / 899.0
GRID = [-100.0] + [100.0 * i for i in range(10)]

rows = {}
with open(SRC, encoding="utf-8-sig") as f:
    r = csv.reader(f)
    next(r)
    for n, t, fc in r:
        rows.setdefault(float(n), []).append((float(t), float(fc)))

speeds = sorted(rows)
table = []
for n in speeds:
    pts = sorted(rows[n])
    out = []
    for tg in GRID:
        if tg <= pts[0][0]:
            out.append(0.0)
            continue
        for (t0, f0), (t1, f1) in zip(pts, pts[1:]):
            if tg <= t1:
                out.append(f0 + (tg - t0) * (f1 - f0) / (t1 - t0))
                break
        else:
            (t0, f0), (t1, f1) = pts[-2], pts[-1]
            out.append(f1 + (tg - t1) * (f1 - f0) / (t1 - t0))
    table.append([max(0.0, v * K) for v in out])

fmt = lambda xs: ", ".join(f"{x:.1f}" for x in xs)
print("[engine.fuel_map]")
print(f"speed_rpm = [{fmt(speeds)}]")
print(f"torque_nm = [{fmt([t * K for t in GRID])}]")
print("fuel_g_per_h = [")
for row in table:
    print(f"  [{fmt(row)}],")
print("]")
