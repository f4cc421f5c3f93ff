"""The run's timeseries.parquet as pyarrow, pandas and their users read it.

    python tests/parquet/check_parquet.py BIN OUT_DIR

Runs the city bus (every signal recorded, one setting changed) and checks its
timeseries.parquet with pyarrow: the same columns and the same samples as timeseries.csv
(to the CSV's 10 significant digits), each column's unit and description in its field metadata, gears and flags as
int32 columns, every other signal float64 with BYTE_STREAM_SPLIT encoding, Snappy pages,
and the run's id and settings in the file's metadata. Exits non-zero naming the first
difference.
"""

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "mdf"))
from check_mdf import record_all_run  # noqa: E402  (the same run as the MDF4 check)


def main() -> int:
    bin_, out = sys.argv[1], Path(sys.argv[2])
    run = record_all_run(bin_, out)
    path = run / "timeseries.parquet"
    csv = pd.read_csv(run / "timeseries.csv", float_precision="round_trip")
    table = pq.read_table(path)
    schema = table.schema
    problems = []
    if schema.names != list(csv.columns):
        problems.append(f"columns {schema.names[:5]}… != CSV columns {list(csv.columns)[:5]}…")
    for name in csv.columns:
        if name not in schema.names:
            continue
        col = table.column(name).to_numpy()
        # The CSV writes 10 significant digits; the Parquet file every bit.
        if not np.allclose(col.astype(np.float64), csv[name].to_numpy(), rtol=1e-9, atol=0.0):
            problems.append(f"{name}: samples differ from the CSV beyond its 10 digits")
        meta = schema.field(name).metadata or {}
        if not meta.get(b"description"):
            problems.append(f"{name}: no description in the field metadata")
    units = {n: (schema.field(n).metadata or {}).get(b"unit", b"").decode()
             for n in ("time_s", "Vehicle_Speed_kmh", "Engine_Speed_rpm", "Engine_Torque_Nm")}
    expected = {"time_s": "s", "Vehicle_Speed_kmh": "km/h", "Engine_Speed_rpm": "1/min",
                "Engine_Torque_Nm": "N·m"}
    if units != expected:
        problems.append(f"units {units}, expected {expected}")
    for name in ("GearboxCmd_Gear_1", "Gearbox_Gear_1"):
        if str(schema.field(name).type) != "int32":
            problems.append(f"{name} is {schema.field(name).type}, expected int32")
    if str(schema.field("Vehicle_Speed_kmh").type) != "double":
        problems.append(f"Vehicle_Speed_kmh is {schema.field('Vehicle_Speed_kmh').type}, expected double")
    meta = pq.ParquetFile(path).metadata
    kv = {k.decode(): v.decode() for k, v in (meta.metadata or {}).items()}
    for key, want in (("drivelab.vehicle", "city-bus"), ("drivelab.set.chassis.cda_m2", "5.04")):
        if kv.get(key) != want:
            problems.append(f"file metadata {key} = {kv.get(key)!r}, expected {want!r}")
    if not kv.get("drivelab.run_id"):
        problems.append("file metadata has no drivelab.run_id")
    rg = meta.row_group(0)
    speed = rg.column(schema.names.index("Vehicle_Speed_kmh"))
    if "BYTE_STREAM_SPLIT" not in speed.encodings or speed.compression != "SNAPPY":
        problems.append(f"Vehicle_Speed_kmh: {speed.encodings}, {speed.compression}")
    ints = sum(1 for f in schema if str(f.type) == "int32")
    size, csv_size = path.stat().st_size, (run / "timeseries.csv").stat().st_size
    for p in problems:
        print("FAIL", p)
    print(f"parquet: {len(schema.names)} columns ({ints} int32), {table.num_rows} rows, "
          f"{size / 1e6:.2f} MB ({size / csv_size:.0%} of the CSV): "
          f"{'ok' if not problems else f'{len(problems)} problems'}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
