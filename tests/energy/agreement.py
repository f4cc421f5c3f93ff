#!/usr/bin/env python3
"""The energy mode against the forward mode on the same vehicle files: fuel, distance, the
energy terms that differ most, and the time each run took (its model core, summary.json
`wall_time_s`).

    python3 tests/energy/agreement.py [BIN] [--check]

prints a Markdown table (the README's); with --check, exits 1 when a case is outside its
tolerance (2 % on smooth cycles and missions, 4 % in stop-and-go).
"""
import json, os, subprocess, sys, tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))

# (vehicle, --cycle or --mission, name, kind, tolerance %)
CASES = [
    ("city-bus", "--cycle", "hwfet", "smooth", 2.0),
    ("long-haul-40t", "--mission", "long_haul", "smooth", 2.0),
    ("delivery-truck-12t", "--mission", "regional_delivery", "smooth", 2.0),
    ("coach-24t", "--mission", "coach", "smooth", 2.0),
    ("city-bus", "--cycle", "manhattan_bus", "stop-and-go", 4.0),
    ("delivery-truck-12t", "--mission", "urban_delivery", "stop-and-go", 4.0),
    ("city-bus", "--mission", "citybus_urban", "stop-and-go", 4.0),
    # Not held to a tolerance: the forward driver's speed error (RMSE 4 km/h against 1.4 in
    # the energy mode) brakes 2.5 kWh more on this mission (see the README).
    ("long-haul-40t", "--mission", "regional_delivery", "smooth", None),
]


def run(binary, work, args, mode):
    out = os.path.join(work, "-".join(a.strip("-") for a in args) + "-" + mode)
    cmd = [binary, "run", "--quiet", "--workspace", os.path.join(work, "ws"), "--out", out,
           "--mode", mode] + args
    subprocess.run(cmd, check=True, cwd=ROOT, stderr=subprocess.DEVNULL)
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    check = "--check" in sys.argv
    binary = os.path.abspath(args[0] if args else os.path.join(ROOT, "target/release/drivelab"))
    print("| vehicle | cycle / mission | kind | fuel forward (kg) | fuel energy (kg) | Δ fuel | brakes fwd / energy (kWh) | clutch fwd / energy (kWh) | core time fwd / energy |")
    print("|---|---|---|---|---|---|---|---|---|")
    bad = []
    with tempfile.TemporaryDirectory() as work:
        for vehicle, flag, name, kind, tol in CASES:
            a = ["--vehicle", vehicle, flag, name]
            f = run(binary, work, a, "forward")
            e = run(binary, work, a, "energy")
            d = 100.0 * (e["fuel_kg"] - f["fuel_kg"]) / f["fuel_kg"]
            tol_s = f"≤ {tol:g} %" if tol is not None else "(see note)"
            print(f"| {vehicle} | {name} | {kind}, {tol_s} | {f['fuel_kg']:.3f} | {e['fuel_kg']:.3f} | "
                  f"{d:+.2f} % | {f['energy_kwh']['brakes']:.2f} / {e['energy_kwh']['brakes']:.2f} | "
                  f"{f['energy_kwh']['clutch']:.2f} / {e['energy_kwh']['clutch']:.2f} | "
                  f"{f['wall_time_s'] * 1e3:.0f} ms / {e['wall_time_s'] * 1e3:.2f} ms |")
            for s in (f, e):
                if s["energy_residual_pct"] > 1e-6:
                    bad.append(f"{vehicle} {name} {s['mode']}: residual {s['energy_residual_pct']} %")
            if tol is not None and abs(d) > tol:
                bad.append(f"{vehicle} {name}: {d:+.2f} % beyond {tol} %")
    for b in bad:
        print("FAIL", b, file=sys.stderr)
    if check and bad:
        sys.exit(1)


if __name__ == "__main__":
    main()
