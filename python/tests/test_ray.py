"""A 64-variant sweep through Ray gives the table of ``drivelab sweep``.

CI starts a local head first (``ray start --head``) and sets RAY_ADDRESS to it, so the tasks
run on that cluster's workers, not in this process. Without RAY_ADDRESS the test starts a
local Ray itself.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pandas as pd

import drivelab.ray

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("DRIVELAB_BIN", str(ROOT / "target" / "release" / "drivelab"))
STUDY = ROOT / "examples" / "studies" / "city_bus_64.toml"


def test_ray_sweep_is_the_command_lines_table(tmp_path):
    df = drivelab.ray.sweep(STUDY, address=os.environ.get("RAY_ADDRESS"))
    subprocess.run(
        [BIN, "sweep", str(STUDY), "--quiet", "--workspace", str(tmp_path)], check=True
    )
    table = pd.read_csv(tmp_path / "sweeps" / "city-bus-64" / "table.csv")
    assert len(df) == 64 and (df.status == "done").all()
    # Same plan, same runs, same numbers: every column but none.
    pd.testing.assert_frame_equal(df, table)
    # The physics holds across the samples: aero energy grows with the drag area.
    per_cda = df["energy_kwh.aero"] / df["chassis.cda_m2"]
    assert per_cda.std() / per_cda.mean() < 0.05
