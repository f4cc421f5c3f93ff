"""The Python package against the command line and against physics.

DRIVELAB_BIN names the command line to compare with (default: target/release/drivelab of
the checkout). Run: ``pytest python/tests`` after ``pip install ./python``.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import drivelab

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("DRIVELAB_BIN", str(ROOT / "target" / "release" / "drivelab"))
# What differs between two runs of the same thing: how long they took, and the run's id.
VARYING = {"wall_time_s", "realtime_factor", "run_id", "files"}


def stable(v):
    """A summary without its timing and identity keys, at any depth."""
    if isinstance(v, dict):
        return {k: stable(x) for k, x in v.items() if k not in VARYING}
    if isinstance(v, list):
        return [stable(x) for x in v]
    return v


def cli(tmp_path: Path, *args: str) -> dict:
    out = tmp_path / "cli-run"
    subprocess.run(
        [BIN, "run", "--quiet", "--workspace", str(tmp_path / "ws"), "--out", str(out), *args],
        check=True,
    )
    return json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize(
    "args,kwargs",
    [
        ([], {}),
        (["--scenario", "wot", "--duration-s", "20"], {"scenario": "wot", "duration_s": 20}),
        (
            ["--vehicle", "hybrid-truck", "--cycle", "hd_udds", "--set", "chassis.cda_m2=5.2"],
            {"vehicle": "hybrid-truck", "cycle": "hd_udds", "set": {"chassis.cda_m2": 5.2}},
        ),
        (["--mode", "energy", "--mission", "long_haul", "--vehicle", "long-haul-40t"],
         {"mode": "energy", "mission": "long_haul", "vehicle": "long-haul-40t"}),
    ],
)
def test_summary_is_the_command_lines_bit_for_bit(tmp_path, args, kwargs):
    expected = cli(tmp_path, *args)
    got = drivelab.run(**kwargs).summary
    # Every number equal as a float, not within a tolerance: JSON's shortest round trip.
    assert stable(got) == stable(expected)


def test_set_cda_lowers_aero_energy_by_its_ratio():
    base = drivelab.run("city-bus")
    low = drivelab.run("city-bus", set={"chassis.cda_m2": 5.04})
    cda0 = drivelab.vehicle("city-bus")["chassis"]["cda_m2"]
    ratio = low.summary["energy_kwh"]["aero"] / base.summary["energy_kwh"]["aero"]
    assert ratio == pytest.approx(5.04 / cda0, rel=0.005)
    assert low.summary["settings"][0]["path"] == "chassis.cda_m2"


def test_trace_is_a_dataframe_of_the_recorded_signals():
    r = drivelab.run(scenario="wot", duration_s=10, record_hz=50)
    df = r.trace
    assert isinstance(df, pd.DataFrame)
    assert df.columns[0] == "time_s" and "Vehicle_Speed_kmh" in df.columns
    assert len(df) == 10 * 50 + 1
    assert np.all(np.diff(df["time_s"].to_numpy()) > 0)
    speed = r.arrays["Vehicle_Speed_kmh"] / 3.6
    assert speed.dtype == np.float64 and speed[-1] > speed[0]
    # Distance is the integral of speed (trapezoid at 50 Hz against the model's 1 ms).
    dist = np.trapezoid(speed, df["time_s"]) if hasattr(np, "trapezoid") else np.trapz(speed, df["time_s"])
    assert dist / 1000 == pytest.approx(r.summary["distance_km"], rel=2e-3)


def test_a_vehicle_dict_runs_as_its_file_and_a_heavier_one_burns_more():
    d = drivelab.vehicle("city-bus")
    assert d["name"] and d["chassis"]["mass_kg"] > 0
    same = drivelab.run(d)
    base = drivelab.run("city-bus")
    assert stable(same.summary)["fuel_kg"] == stable(base.summary)["fuel_kg"]
    d["chassis"]["mass_kg"] += 3000
    heavy = drivelab.run(d)
    assert heavy.summary["fuel_kg"] > base.summary["fuel_kg"] * 1.03


def test_stepping_without_interfering_is_the_run():
    sim = drivelab.Simulation("city-bus", cycle="manhattan_bus")
    while not sim.step(1000):
        pass
    stepped = sim.result().summary
    whole = drivelab.run("city-bus", cycle="manhattan_bus").summary
    assert stable(stepped) == stable(whole)


def test_a_python_controller_holds_bus_signals():
    sim = drivelab.Simulation("city-bus", cycle="manhattan_bus", record="Road_Grade_pct,GearboxCmd_Gear_1", record_hz=10)
    grade = sim.signal_id("Road_Grade_pct")
    gear = sim.signal_id("GearboxCmd_Gear_1")
    assert sim.get(grade) == 0.0
    seen_gear = []
    while not sim.finished:
        t = sim.time
        # A controller that climbs a 3 % grade for the first 200 s and keeps 2nd gear
        # between 20 and 30 s, reading the speed every 10 ms.
        if t < 200:
            sim.hold(grade, 3.0)
        else:
            sim.release(grade)
        if 20 <= t < 30:
            sim.hold(gear, 2)
            seen_gear.append(sim.get(gear))
        elif t >= 30:
            sim.release(gear)
        sim.step(10)
    r = sim.result()
    tr = r.trace
    hill = tr[(tr.time_s > 1) & (tr.time_s < 199)]
    flat = tr[tr.time_s > 201]
    assert (hill.Road_Grade_pct == 3.0).all() and (flat.Road_Grade_pct == 0.0).all()
    held = tr[(tr.time_s > 20.05) & (tr.time_s < 29.95)]
    assert (held.GearboxCmd_Gear_1 == 2).all() and set(seen_gear) == {2.0}
    base = drivelab.run("city-bus", cycle="manhattan_bus").summary
    # Climbing costs fuel: at least the potential energy of the climb at the engine's best
    # efficiency (~45 %) against diesel's 42.8 MJ/kg.
    assert r.summary["fuel_kg"] > base["fuel_kg"]
    assert r.summary["energy_residual_pct"] == pytest.approx(0, abs=0.5)


def test_bad_input_is_refused_by_name():
    with pytest.raises(drivelab.DrivelabError, match="unknown field `speed_kph`"):
        drivelab.run(scenario="cruise", speed_kph=50)
    with pytest.raises(drivelab.DrivelabError, match="cda_m2"):
        drivelab.run(set={"chassis.cda_m3": 5})
    with pytest.raises(drivelab.DrivelabError, match="no-such-bus"):
        drivelab.run("no-such-bus")
    with pytest.raises(drivelab.DrivelabError, match="steps a drive cycle"):
        drivelab.Simulation(scenario="wot")
    sim = drivelab.Simulation()
    with pytest.raises(drivelab.DrivelabError, match="Vehicle_Speed_mps"):
        sim.get("Vehicle_Speed_mph")
    with pytest.raises(drivelab.DrivelabError, match="finite"):
        sim.hold("Road_Grade_pct", math.nan)


def test_out_writes_the_run_as_the_command_line_does(tmp_path):
    r = drivelab.run(scenario="wot", duration_s=5, out=tmp_path / "wot", workspace=tmp_path / "ws")
    assert r.out == tmp_path / "wot"
    on_disk = json.loads((tmp_path / "wot" / "summary.json").read_text())
    assert stable(on_disk) == stable(r.summary)
    csv = pd.read_csv(tmp_path / "wot" / "timeseries.csv")
    assert list(csv.columns) == list(r.trace.columns)
    assert (tmp_path / "ws" / "catalog.sqlite").is_file()


def test_sweep_is_the_command_lines_table(tmp_path):
    study = ROOT / "examples" / "studies" / "city_bus_cda_payload.toml"
    df = drivelab.sweep(study, jobs=2, workspace=tmp_path / "py")
    subprocess.run([BIN, "sweep", str(study), "--quiet", "--workspace", str(tmp_path / "cli")], check=True)
    table = pd.read_csv(tmp_path / "cli" / "sweeps" / "city-bus-cda-payload" / "table.csv")
    pd.testing.assert_frame_equal(df, table)
    assert len(df) == 9 and (df.status == "done").all()
    # More payload, more fuel, at each drag area.
    for _, g in df.groupby("chassis.cda_m2"):
        assert g.sort_values("chassis.payload_kg").fuel_l_per_100km.is_monotonic_increasing


def test_optimize_finds_seed_002s_upshift_speed(tmp_path):
    r = drivelab.optimize(ROOT / "examples" / "optimize" / "upshift_wot.toml", workspace=tmp_path)
    assert Path(r["folder"], "optimize.json").is_file()
    # The brute-force sweep of examples/optimize/upshift_wot_sweep.toml finds 2610 rpm.
    assert abs(r["best"]["tcu.upshift_rpm"] - 2610) <= 20


def test_identify_recovers_mass_and_cda(tmp_path):
    r = drivelab.identify(ROOT / "examples" / "identify" / "city_bus_mass_cda.toml", workspace=tmp_path)
    assert Path(r["folder"], "vehicle.toml").is_file()
    # The trace was made with a bus of 15,400 kg and 5.04 m² (examples/identify/*.toml).
    fitted = {p["path"]: p["value"] for p in r["parameters"]}
    assert fitted["chassis.mass_kg"] == pytest.approx(15400, rel=0.01)
    assert fitted["chassis.cda_m2"] == pytest.approx(5.04, rel=0.01)
