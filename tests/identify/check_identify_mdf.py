"""`drivelab identify` from an MDF4 measurement, as a test engineer's logger would give it.

    python tests/identify/check_identify_mdf.py BIN OUT_DIR

Writes the example's measured trace (examples/identify/city_bus_measured.csv) as MDF4 with
asammdf (master channel `time`, one channel per column), fits the same parameters from it and
from the CSV, and checks that the two fits agree (same samples, same fit) and that they
recover the bus that made the trace (15,400 kg, 5.04 m²) within 1 %.
"""

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
from asammdf import MDF, Signal

ROOT = Path(__file__).resolve().parents[2]


def fit(bin_, toml, ws):
    subprocess.run([bin_, "identify", str(toml), "--quiet", "--workspace", str(ws)], check=True)
    name = next(l.split('"')[1] for l in toml.read_text().splitlines() if l.startswith("name ="))
    r = json.loads((ws / "identify" / name / "identify.json").read_text())
    return {p["path"]: p["value"] for p in r["parameters"]}


def main() -> int:
    bin_, out = sys.argv[1], Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    example = ROOT / "examples" / "identify"
    df = pd.read_csv(example / "city_bus_measured.csv")
    t = df["time_s"].to_numpy()
    mdf = MDF(version="4.10")
    mdf.append([Signal(df[c].to_numpy(dtype=float), t, name=c) for c in df.columns if c != "time_s"])
    mdf.save(out / "city_bus_measured.mf4", overwrite=True)
    text = (example / "city_bus_mass_cda.toml").read_text()
    csv_toml = out / "csv.toml"
    csv_toml.write_text(text.replace('file = "city_bus_measured.csv"', f'file = "{example / "city_bus_measured.csv"}"'))
    mdf_toml = out / "mdf.toml"
    mdf_toml.write_text(
        text.replace('file = "city_bus_measured.csv"', 'file = "city_bus_measured.mf4"')
        .replace('time = "time_s"', 'time = "time"')
        .replace('name = "city-bus-mass-cda"', 'name = "city-bus-mass-cda-mdf"')
    )
    a, b = fit(bin_, csv_toml, out / "ws"), fit(bin_, mdf_toml, out / "ws")
    problems = [f"{k}: CSV {a[k]} != MDF4 {b[k]}" for k in a if abs(a[k] - b[k]) > 1e-9 * abs(a[k])]
    for k, truth in (("chassis.mass_kg", 15400.0), ("chassis.cda_m2", 5.04)):
        if abs(b[k] / truth - 1) > 0.01:
            problems.append(f"{k}: {b[k]} not within 1 % of {truth}")
    for p in problems:
        print("FAIL", p)
    print(f"identify from MDF4: mass {b['chassis.mass_kg']:.1f} kg, CdA {b['chassis.cda_m2']:.4f} m² "
          f"(CSV: {a['chassis.mass_kg']:.1f}, {a['chassis.cda_m2']:.4f}): {'ok' if not problems else 'FAIL'}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
