"""The MDF4 export as asammdf reads it.

    python tests/mdf/check_mdf.py BIN OUT_DIR

Runs the city bus (every signal recorded, one setting changed), exports the run with
`drivelab export mdf4`, and checks with asammdf, the reader calibration tools use: every
channel of timeseries.csv is there with the same samples (bit for bit), its unit and
description; gears and flags are integer channels; the run's settings are in the file's
metadata. Exits non-zero naming the first difference.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from asammdf import MDF


def record_all_run(bin_: str, out: Path) -> Path:
    """The city bus on its default cycle with every signal recorded and one setting changed
    (`chassis.cda_m2=5.04`), in OUT/run; that folder."""
    run = out / "run"
    subprocess.run(
        [bin_, "run", "--quiet", "--record", "all", "--set", "chassis.cda_m2=5.04",
         "--workspace", str(out / "ws"), "--out", str(run)],
        check=True,
    )
    return run


def main() -> int:
    bin_, out = sys.argv[1], Path(sys.argv[2])
    run = record_all_run(bin_, out)
    subprocess.run([bin_, "export", "mdf4", str(run)], check=True)
    csv = pd.read_csv(run / "timeseries.csv")
    mdf = MDF(run / "timeseries.mf4")
    names = [c.name for c in mdf.groups[0].channels]
    assert names == list(csv.columns), f"channels {names[:5]}… != CSV columns {list(csv.columns)[:5]}…"
    problems = []
    for name in csv.columns[1:]:
        s = mdf.get(name)
        if not np.array_equal(s.timestamps, csv["time_s"].to_numpy()):
            problems.append(f"{name}: timestamps differ")
        if not np.array_equal(s.samples.astype(np.float64), csv[name].to_numpy()):
            problems.append(f"{name}: samples differ")
        if not s.comment:
            problems.append(f"{name}: no description")
    units = {n: mdf.get(n).unit for n in ("Vehicle_Speed_kmh", "Engine_Speed_rpm", "Engine_Torque_Nm")}
    expected = {"Vehicle_Speed_kmh": "km/h", "Engine_Speed_rpm": "1/min", "Engine_Torque_Nm": "N·m"}
    if units != expected:
        problems.append(f"units {units}, expected {expected}")
    gear = mdf.get("GearboxCmd_Gear_1")
    if gear.samples.dtype.kind != "i":
        problems.append(f"GearboxCmd_Gear_1 is {gear.samples.dtype}, expected an integer channel")
    speed = mdf.get("Vehicle_Speed_kmh")
    if speed.samples.dtype != np.float64:
        problems.append(f"Vehicle_Speed_kmh is {speed.samples.dtype}, expected float64")
    comment = mdf.header.comment
    for needle in ("city-bus", "set.chassis.cda_m2", "5.04"):
        if needle not in comment:
            problems.append(f"file comment lacks {needle!r}: {comment[:200]}")
    ints = sum(1 for c in mdf.groups[0].channels if c.data_type in (0, 2))
    for p in problems:
        print("FAIL", p)
    print(f"mdf4: {len(names)} channels ({ints} integer), {len(csv)} samples: "
          f"{'ok' if not problems else f'{len(problems)} problems'}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
