#!/usr/bin/env python3
"""Golden results of every preset and scenario: freeze them, or check a build against them.

    python3 tests/golden/golden.py freeze [BIN]   # writes tests/golden/expected/*.json
    python3 tests/golden/golden.py freeze-missing [BIN]   # freezes only cases with no file yet
    python3 tests/golden/golden.py check  [BIN]   # runs the cases again, compares, exit 1 on a difference

Each case (tests/golden/cases.txt) is `drivelab run ARGS --record-hz 10`; what is kept is the
summary.json without its timings and key signals of the trace (speed, distance, engine speed
and torque, gear, clutch state, fuel, state of charge) decimated to one row every 10 s. A
number differs when its relative difference exceeds 1e-9 (absolute 1e-9 near zero; the energy
residual, rounding noise by construction, within 1e-6 kWh).
"""
import csv, json, math, os, subprocess, sys, tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SKIP = {"wall_time_s", "realtime_factor", "run_id", "files"}
REL = 1e-9
KEY = {"Vehicle_Speed_kmh", "Vehicle_Distance_m", "Engine_Speed_rpm", "Engine_Torque_Nm",
       "Gearbox_Gear_1", "Clutch_State_1", "Engine_FuelMass_kg", "Battery_Soc_pct"}


def cases():
    with open(os.path.join(HERE, "cases.txt")) as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            name, args = (s.strip() for s in line.split("|", 1))
            yield name, args.split()


def run_case(binary, name, args, work):
    out = os.path.join(work, name)
    cmd = [binary, "run", "--quiet", "--workspace", os.path.join(work, "ws"), "--out", out] + args
    subprocess.run(cmd, check=True, cwd=ROOT)
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    for k in SKIP:
        summary.pop(k, None)
    with open(os.path.join(out, "timeseries.csv")) as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    cols = [0] + [i for i, n in enumerate(header) if n in KEY]
    keep, next_t = [], -1e300
    for r in body:
        t = float(r[0])
        if t >= next_t - 1e-9:
            keep.append([float(r[i]) for i in cols])
            next_t = t + 10.0
    if body and keep[-1][0] != float(body[-1][0]):
        keep.append([float(body[-1][i]) for i in cols])
    header = [header[i] for i in cols]
    return {"args": args, "summary": summary, "trace": {"names": header, "rows": keep}}


NEW = set()


def differ(a, b, path):
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if k in SKIP:
                continue
            if k not in b:
                out.append(f"{path}.{k}: only in expected")
                continue
            if k not in a:
                # A new output (a key the frozen results predate) changes no result.
                NEW.add(f"{path}.{k}")
                continue
            out += differ(a[k], b[k], f"{path}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: length {len(a)} → {len(b)}"]
        out = []
        for i, (x, y) in enumerate(zip(a, b)):
            out += differ(x, y, f"{path}[{i}]")
            if len(out) > 20:
                break
        return out
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        if math.isnan(a) and math.isnan(b):
            return []
        tol = 1e-6 if path.endswith("residual") or path.endswith("residual_pct") else max(REL * max(abs(a), abs(b)), 1e-9)
        return [] if abs(a - b) <= tol else [f"{path}: {a!r} → {b!r} (rel {abs(a-b)/max(abs(a),abs(b),1e-300):.2e})"]
    return [] if a == b else [f"{path}: {a!r} → {b!r}"]


def main():
    mode = sys.argv[1] if len(sys.argv) > 1 else "check"
    binary = os.path.abspath(sys.argv[2]) if len(sys.argv) > 2 else os.path.join(ROOT, "target", "release", "drivelab")
    expected_dir = os.path.join(HERE, "expected")
    os.makedirs(expected_dir, exist_ok=True)
    failures = 0
    with tempfile.TemporaryDirectory() as work:
        for name, args in cases():
            got = run_case(binary, name, args, work)
            path = os.path.join(expected_dir, name + ".json")
            if mode == "freeze-missing" and os.path.exists(path):
                continue
            if mode in ("freeze", "freeze-missing"):
                with open(path, "w") as f:
                    json.dump(got, f, sort_keys=True)
                    f.write("\n")
                print(f"froze {name}")
                continue
            if not os.path.exists(path):
                failures += 1
                print(f"MISSING {name}: no {os.path.relpath(path, ROOT)} (freeze it: golden.py freeze-missing)")
                continue
            with open(path) as f:
                want = json.load(f)
            d = differ(want["summary"], got["summary"], "summary") + differ(want["trace"], got["trace"], "trace")
            if d:
                failures += 1
                print(f"DIFFERS {name}:")
                for line in d[:20]:
                    print("   ", line)
            else:
                print(f"same    {name}")
    if NEW:
        print("new outputs (not in the frozen results, not compared): " + ", ".join(sorted({n.split('[')[0] for n in NEW})))
    if failures:
        print(f"{failures} golden case(s) differ")
        sys.exit(1)


if __name__ == "__main__":
    main()
