#!/usr/bin/env python3
"""Checks drivelab's FMU export, FMI 2.0 and FMI 3.0, with the tools an importer uses (CI,
issues 6 and 18). For each version:

  1. `fmpy validate` finds no problem in the FMU (its XML schema, model structure, units; for
     FMI 3.0 also the one independent variable and unique value references);
  2. FMI 2.0 only: `fmutool -check` finds it compliant with FMI 2.0 (fmutool checks no other
     version);
  3. `fmpy simulate` over its cycle gives the vehicle speed trace `drivelab run` gives for the
     same vehicle and cycle, to 1e-6 km/h at every 0.1 s (the same core at the same step:
     the difference is the CSV's printing);
  4. with an input — the road grade held at 2 % through override.Road_Grade_pct — fmpy's
     trace matches `drivelab run --override Road_Grade_pct=2`, and differs from the flat run;
  5. with a parameter — chassis.mass_kg = 25000 — fmpy's fuel matches a `drivelab run` of a
     vehicle file with that mass.

  python3 tests/fmu/check_fmu.py DRIVELAB_BIN WORK_DIR
"""
import csv
import os
import re
import subprocess
import sys

from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

drivelab, work = sys.argv[1], sys.argv[2]
os.makedirs(work, exist_ok=True)
problems = []


def sh(*args):
    r = subprocess.run(args, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"FAIL: {' '.join(args)}\n{r.stdout}\n{r.stderr}")
    return r.stdout


def export(version):
    fmu = os.path.join(work, f"city-bus-fmi{version}.fmu")
    sh(drivelab, "fmu", "--vehicle", "city-bus", "--cycle", "manhattan_bus",
       "--fmi-version", str(version), "-o", fmu)
    found = validate_fmu(fmu)
    if found:
        problems.append(f"FMI {version}: fmpy validate: {found}")
    if version == 2:
        check = sh(os.path.join(os.path.dirname(sys.executable), "fmutool"), "-input", fmu,
                   "-check")
        if "compliant with FMI-2.0" not in check or re.search(r"\bERROR\b", check):
            problems.append(f"fmutool -check:\n{check}")
    return fmu


def run(name, *extra, vehicle="city-bus"):
    out = os.path.join(work, name)
    sh(drivelab, "run", "--quiet", "--vehicle", vehicle, "--cycle", "manhattan_bus",
       "--record", "Vehicle_Speed_kmh,Engine_FuelMass_kg", "--record-hz", "10", "--out", out,
       *extra)
    rows = list(csv.DictReader(open(os.path.join(out, "timeseries.csv"))))
    return {round(float(r["time_s"]), 3): r for r in rows}


def fmpy_run(fmu, start_values):
    res = simulate_fmu(fmu, output_interval=0.1, start_values=start_values,
                       output=["Vehicle_Speed_kmh", "Engine_FuelMass_kg"])
    return {round(float(t), 3): (v, m) for t, v, m in
            zip(res["time"], res["Vehicle_Speed_kmh"], res["Engine_FuelMass_kg"])}


def compare(label, fm, ref, tol=1e-6):
    common = sorted(set(fm) & set(ref))
    if len(common) < 0.99 * len(ref):
        problems.append(f"{label}: only {len(common)} of {len(ref)} samples in common")
    worst = max(abs(fm[t][0] - float(ref[t]["Vehicle_Speed_kmh"])) for t in common)
    fuel = abs(fm[common[-1]][1] - float(ref[common[-1]]["Engine_FuelMass_kg"]))
    print(f"{label}: {len(common)} samples, max |Δv| {worst:.2e} km/h, "
          f"fuel {fm[common[-1]][1]:.6f} kg (Δ {fuel:.1e})")
    if worst > tol:
        problems.append(f"{label}: vehicle speed differs by {worst} km/h")
    if fuel > 1e-6:
        problems.append(f"{label}: fuel differs by {fuel} kg")
    return worst


refs = {"flat": run("ref"), "grade": run("ref-grade", "--override", "Road_Grade_pct=2")}
vehicle = open(os.path.join(work, "ref", "vehicle.toml")).read()
heavy_file = os.path.join(work, "heavy.toml")
heavy_text, n = re.subn(r"(?m)^mass_kg = .*$", "mass_kg = 25000.0", vehicle, count=1)
assert n == 1, "mass_kg not found in vehicle.toml"
open(heavy_file, "w").write(heavy_text)
refs["heavy"] = run("ref-heavy", vehicle=heavy_file)
for version in (2, 3):
    fmu = export(version)
    flat = fmpy_run(fmu, {})
    compare(f"FMI {version}, no inputs", flat, refs["flat"])
    graded = fmpy_run(fmu, {"override.Road_Grade_pct": 2.0, "override.Road_Grade_pct.on": True})
    compare(f"FMI {version}, grade 2 % input", graded, refs["grade"])
    if max(abs(graded[t][0] - flat[t][0]) for t in flat if t in graded) < 0.1:
        problems.append(f"FMI {version}: the grade input changed nothing")
    compare(f"FMI {version}, mass 25000 kg parameter",
            fmpy_run(fmu, {"chassis.mass_kg": 25000.0}), refs["heavy"])
if problems:
    print("FAIL:\n  " + "\n  ".join(problems))
    sys.exit(1)
print("ok: FMI 2.0 and 3.0: fmpy validate, fmutool -check (2.0), fmpy simulate = drivelab run")
