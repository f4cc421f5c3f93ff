"""What the Python API adds to a run: `drivelab.run` against the same run inside Rust.

    python python/bench/overhead.py [--runs N] [--vehicle V] [--cycle C]

Both sides run the same request N times, interleaved in rounds (so a busy machine slows
both alike); each side's time per run is the median over rounds. The native side is the
service's prepare + run + summary with nothing crossing to Python; the Python side adds the
request's JSON, the summary's parsing and the trace's hand-over to numpy (the DataFrame is
built only when `.trace` is read, and is timed separately).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import drivelab
from drivelab import _drivelab


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="runs per side and round")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--vehicle", default="city-bus")
    ap.add_argument("--cycle", default="manhattan_bus")
    a = ap.parse_args()
    req = json.dumps({"vehicle": a.vehicle, "cycle": a.cycle})
    drivelab.run(a.vehicle, cycle=a.cycle)  # warm: file caches, first-touch allocations
    native, python, frame = [], [], []
    for _ in range(a.rounds):
        native.append(_drivelab.bench_native(req, a.runs))
        t0 = time.perf_counter()
        for _ in range(a.runs):
            r = drivelab.run(a.vehicle, cycle=a.cycle)
        python.append((time.perf_counter() - t0) / a.runs)
        t0 = time.perf_counter()
        r.trace
        frame.append(time.perf_counter() - t0)
    n, p, f = (statistics.median(x) for x in (native, python, frame))
    print(f"{a.vehicle} on {a.cycle}: {a.rounds} rounds x {a.runs} runs per side")
    print(f"  in Rust (prepare, run, summary)   {n * 1e3:8.2f} ms per run")
    print(f"  drivelab.run from Python          {p * 1e3:8.2f} ms per run  ({(p / n - 1) * 100:+.1f} %)")
    print(f"  .trace (DataFrame, on first use)  {f * 1e3:8.2f} ms")


if __name__ == "__main__":
    main()
