#!/usr/bin/env python3
"""CI check of `drivelab identify` (issue 14's acceptance): the city bus's mass and drag area
recovered within 1 % from synthetic measured traces with sensor noise, in the forward mode.

1. The committed example (examples/identify/city_bus_mass_cda.toml: a bus of 15,400 kg and
   5.04 m² on the HD-UDDS, logged at 2 Hz), fitted from the city-bus file's 14,000 kg and 5.6 m².
2. A fresh trace of the same bus with other noise (tests/identify/make_trace.py, seed 7).
3. The fitted vehicle file, run on the cycle, uses the fuel of the true bus within 1 %.

    python3 tests/identify/check_identify.py target/release/drivelab
"""
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
EXAMPLE = os.path.join(ROOT, "examples", "identify", "city_bus_mass_cda.toml")
TRUTH = {"chassis.mass_kg": 15400.0, "chassis.cda_m2": 5.04}
SETS = [f"{k}={v:g}" for k, v in TRUTH.items()]


def identify(bin_, fit, ws):
    subprocess.run([bin_, "identify", "--quiet", fit, "--workspace", ws], check=True)
    name = "city-bus-mass-cda"
    with open(os.path.join(ws, "identify", name, "identify.json")) as f:
        return json.load(f), os.path.join(ws, "identify", name)


def fuel(bin_, ws, vehicle, sets=()):
    out = os.path.join(ws, "run-" + str(abs(hash((vehicle,) + tuple(sets)))))
    cmd = [bin_, "run", "--quiet", "--vehicle", vehicle, "--cycle", "hd_udds", "--out", out]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True)
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)["fuel_kg"]


def check(label, result):
    ok = True
    for p in result["parameters"]:
        truth = TRUTH[p["path"]]
        err = p["value"] / truth - 1
        lo, hi = p["ci95"]
        inside = "inside" if lo <= truth <= hi else "outside"
        print(f"{label}: {p['path']:<16} {p['value']:10.4f} (truth {truth:g}): {err * 100:+.3f} %, "
              f"95 % interval {lo:.4f} … {hi:.4f} ({inside})")
        ok &= abs(err) < 0.01
    print(f"{label}: {result['evaluations']} simulations, {result['wall_time_s']:.1f} s, {result['termination']}")
    return ok and result["converged"]


def main():
    bin_ = os.path.abspath(sys.argv[1])
    ok = True
    with tempfile.TemporaryDirectory() as ws:
        res, out = identify(bin_, EXAMPLE, ws)
        ok &= check("example", res)
        true_fuel = fuel(bin_, ws, "city-bus", SETS)
        fitted_fuel = fuel(bin_, ws, os.path.join(out, "vehicle.toml"))
        d = fitted_fuel / true_fuel - 1
        print(f"fitted vehicle on hd_udds: {fitted_fuel:.4f} kg fuel against {true_fuel:.4f} kg for the true bus ({d * 100:+.3f} %)")
        ok &= abs(d) < 0.01
        # The same identification on a trace with other noise.
        measured = os.path.join(ws, "seed7.csv")
        subprocess.run([sys.executable, os.path.join(HERE, "make_trace.py"), bin_, "-o", measured,
                        "--cycle", "hd_udds", "--seed", "7"] + sum((["--set", s] for s in SETS), []),
                       check=True)
        with open(EXAMPLE) as f:
            text = f.read().replace('file = "city_bus_measured.csv"', f'file = "{measured}"')
        fit = os.path.join(ws, "seed7.toml")
        with open(fit, "w") as f:
            f.write(text)
        res, _ = identify(bin_, fit, os.path.join(ws, "ws7"))
        ok &= check("seed 7", res)
    print("identify: ok" if ok else "identify: FAILED")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
