#!/usr/bin/env python3
"""A synthetic measured trace for `drivelab identify`: a drivelab run of a vehicle whose true
parameters are known (given as --set), sampled at --hz, with Gaussian sensor noise of fixed
seed on vehicle speed (absolute, none at standstill), engine speed (absolute) and fuel rate
(relative). The gear is recorded without noise.

    python3 tests/identify/make_trace.py target/release/drivelab -o measured.csv \
        --vehicle city-bus --cycle hd_udds \
        --set chassis.mass_kg=15400 --set chassis.cda_m2=5.04

Columns: time_s, speed_kmh, engine_speed_rpm, fuel_rate_gps, gear (what a CAN logger of a bus
gives: wheel-based speed, EEC1 engine speed, LFE fuel rate, ETC2 current gear).
"""
import argparse
import csv
import os
import random
import subprocess
import sys
import tempfile

COLUMNS = [
    ("speed_kmh", "Vehicle_Speed_kmh"),
    ("engine_speed_rpm", "Engine_Speed_rpm"),
    ("fuel_rate_gps", "Engine_FuelRate_gps"),
    ("gear", "Gearbox_Gear_1"),
]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("drivelab")
    ap.add_argument("-o", "--out", required=True)
    ap.add_argument("--vehicle", default="city-bus")
    ap.add_argument("--cycle", default="hd_udds")
    ap.add_argument("--mode", default="forward")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--hz", type=float, default=2.0)
    ap.add_argument("--noise-speed-kmh", type=float, default=0.3)
    ap.add_argument("--noise-rpm", type=float, default=15.0)
    ap.add_argument("--noise-fuel-pct", type=float, default=5.0,
                    help="fuel-rate noise σ, %% of the reading (a flow meter's error scales with the flow)")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [a.drivelab, "run", "--quiet", "--vehicle", a.vehicle, "--cycle", a.cycle,
               "--mode", a.mode, "--record-hz", str(a.hz), "--out", tmp]
        for s in a.set:
            cmd += ["--set", s]
        subprocess.run(cmd, check=True)
        with open(os.path.join(tmp, "timeseries.csv")) as f:
            rows = list(csv.DictReader(f))
    rng = random.Random(a.seed)
    sigma = {
        "speed_kmh": a.noise_speed_kmh,
        "engine_speed_rpm": a.noise_rpm,
        "fuel_rate_gps": a.noise_fuel_pct / 100,
        "gear": 0.0,
    }
    tmp_out = a.out + ".part"
    with open(tmp_out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_s"] + [c for c, _ in COLUMNS])
        for r in rows:
            out = [r["time_s"]]
            for col, sig in COLUMNS:
                x = float(r[sig])
                if col == "fuel_rate_gps":
                    x *= 1.0 + rng.gauss(0.0, sigma[col])  # relative: 0 under fuel cut
                elif col == "speed_kmh" and x > 0.0:
                    x = max(x + rng.gauss(0.0, sigma[col]), 0.0)  # 0 at standstill
                elif col == "engine_speed_rpm":
                    x += rng.gauss(0.0, sigma[col])
                out.append(f"{x:.4f}" if sigma[col] else f"{x:g}")
            w.writerow(out)
    os.replace(tmp_out, a.out)
    print(f"{a.out}: {len(rows)} samples at {a.hz:g} Hz, noise σ: speed "
          f"{a.noise_speed_kmh} km/h, engine speed {a.noise_rpm} rpm, fuel rate {a.noise_fuel_pct} %",
          file=sys.stderr)


if __name__ == "__main__":
    main()
