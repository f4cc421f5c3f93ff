#!/usr/bin/env python3
"""The energy mode against the forward mode on the same vehicle files: fuel, distance, the
energy terms that differ most, and the time each run took (its model core, summary.json
`wall_time_s`).

    python3 tests/energy/agreement.py [BIN] [--check]

prints a Markdown table (the README's); with --check, exits 1 when a case is outside its
tolerance (2 % on smooth cycles and missions, 4 % in stop-and-go).

A second table holds the automatic buses (torque converter, lock-up, power-shift gearboxes),
held to the same tolerances on smooth cycles and the VECTO bus missions (but the suburban
mission, driven with the job's own hard acceleration limits: see its case). On the stop-and-go
drive cycles their energy mode burns 5–7 % more, which two things the forward mode sees and the
quasi-static mode cannot explain, and which are not held to a tolerance: the forward driver
anticipates a start and rolls into a stop, so its bus stands 40–60 s less of the cycle with the
converter stalled (12.7 kW of pump load at idle); and its power shift spans about a second in
which the bus goes on accelerating in the lower gear, where the energy mode shifts at the
threshold and follows the cycle on converter slip.

A third table holds the P2 hybrid truck. Its fuel is corrected to no net change in the
battery's stored energy at the run's own mean engine efficiency,
`m_f·(1 + ΔE_stored/W_engine,+)`, and held to 10 %: the quasi-static hybrid controller starts
and stops the engine within a step and regenerates through shifts, where the forward one
takes its start, sync and clutch-closing phases and does not regenerate during a shift.
The same truck with its machine on the propeller shaft (P3) and at the wheels (P4) closes it.
"""
import pathlib, sys, tempfile

import drivelab_cli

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

# Automatic transmissions, as CASES; `None`: explained in the module doc.
AT_CASES = [
    ("city-bus-at", "--cycle", "hwfet", "smooth", 2.0),
    # Not held to a tolerance since the bus plans with its job's own `test.vacc` (launches to
    # 1.6 m/s², braking to 2 m/s²; `Truck.vacc` allows 1 m/s²): the energy mode burns 4.1 %
    # less, with 5.5 kWh of converter and shift-element slip against the forward mode's 3.5.
    # Under study; with `Truck.vacc` both agreed within 2 %.
    ("city-bus-at", "--mission", "citybus_suburban", "hard launches", None),
    ("city-bus-at", "--mission", "citybus_urban", "stop-and-go", 4.0),
    ("city-bus-at", "--cycle", "manhattan_bus", "stop-and-go", None),
    ("city-bus-at6", "--cycle", "hwfet", "smooth", 2.0),
    ("city-bus-at6", "--cycle", "manhattan_bus", "stop-and-go", None),
]

# The P2 hybrid: (vehicle, flag, name, tolerance % on the charge-corrected fuel)
HYBRID_CASES = [
    ("hybrid-truck", "--cycle", "cbd_truck", 10.0),
    ("hybrid-truck", "--cycle", "manhattan_bus", 10.0),
    ("hybrid-truck", "--cycle", "hd_udds", 10.0),
    ("hybrid-truck", "--cycle", "orange_county_bus", 10.0),
    ("hybrid-truck", "--cycle", "wvu_interstate", 10.0),
    ("hybrid-truck", "--mission", "urban_delivery", 10.0),
    ("hybrid-truck", "--mission", "regional_delivery", 10.0),
    # The same truck with its machine on the propeller shaft (P3, join ratio 3) and at the
    # wheels (P4, join ratio 8), written from the preset by `moved`.
    ("hybrid-truck-p3", "--cycle", "cbd_truck", 10.0),
    ("hybrid-truck-p3", "--cycle", "wvu_interstate", 10.0),
    ("hybrid-truck-p4", "--cycle", "cbd_truck", 10.0),
    ("hybrid-truck-p4", "--cycle", "wvu_interstate", 10.0),
]


# Machine places other than the preset's P2: name suffix → (position, join ratio).
MOVED = {"-p3": ("p3", 3.0), "-p4": ("p4", 8.0)}


def moved(work, vehicle):
    """The vehicle file for `vehicle`: a preset by name, or hybrid-truck with its machine moved."""
    for suffix, (position, ratio) in MOVED.items():
        if vehicle.endswith(suffix):
            preset = pathlib.Path(__file__).resolve().parents[2] / "data/presets" / (vehicle[: -len(suffix)] + ".toml")
            text = preset.read_text()
            new = text.replace('position = "p2"', f'position = "{position}"').replace(
                "join_ratio = 1.0 ", f"join_ratio = {ratio} ")
            if new.count(position) == text.count(position) or f"join_ratio = {ratio} " not in new:
                sys.exit(f"{preset}: no P2 machine with join_ratio = 1.0 to move")
            path = pathlib.Path(work) / (vehicle + ".toml")
            path.write_text(new)
            return str(path)
    return vehicle


def corrected(s):
    """Fuel corrected to no net change in stored energy, kg."""
    return s["fuel_kg"] * (1.0 + s["battery_delta_e_kwh"] / s["energy_kwh"]["engine_positive"])


def run(binary, work, args, mode):
    return drivelab_cli.run(binary, work, args, mode, "-".join(pathlib.Path(a).name.strip("-") for a in args) + "-" + mode)


def fuel_table(binary, work, cases, losses, bad):
    """Forward against energy on `cases`, with the `losses` (energy_kwh keys) side by side."""
    cols = " | ".join(f"{k.replace('_', ' ')} fwd / energy (kWh)" for k in ["brakes"] + losses)
    print(f"| vehicle | cycle / mission | kind | fuel forward (kg) | fuel energy (kg) | Δ fuel | {cols} | core time fwd / energy |")
    print("|---|---|---|---|---|---|" + "---|" * (len(losses) + 1) + "---|")
    for vehicle, flag, name, kind, tol in cases:
        a = ["--vehicle", vehicle, flag, name]
        f = run(binary, work, a, "forward")
        e = run(binary, work, a, "energy")
        d = 100.0 * (e["fuel_kg"] - f["fuel_kg"]) / f["fuel_kg"]
        tol_s = f"≤ {tol:g} %" if tol is not None else "(see note)"
        terms = " | ".join(f"{f['energy_kwh'][k]:.2f} / {e['energy_kwh'][k]:.2f}" for k in ["brakes"] + losses)
        print(f"| {vehicle} | {name} | {kind}, {tol_s} | {f['fuel_kg']:.3f} | {e['fuel_kg']:.3f} | "
              f"{d:+.2f} % | {terms} | "
              f"{f['wall_time_s'] * 1e3:.0f} ms / {e['wall_time_s'] * 1e3:.2f} ms |")
        for s in (f, e):
            if s["energy_residual_pct"] > 1e-6:
                bad.append(f"{vehicle} {name} {s['mode']}: residual {s['energy_residual_pct']} %")
        if tol is not None and abs(d) > tol:
            bad.append(f"{vehicle} {name}: {d:+.2f} % beyond {tol} %")
    print()


def main():
    binary, check = drivelab_cli.arguments()
    bad = []
    with tempfile.TemporaryDirectory() as work:
        fuel_table(binary, work, CASES, ["clutch"], bad)
        fuel_table(binary, work, AT_CASES, ["torque_converter", "shift_elements"], bad)
        print("| vehicle | cycle / mission | fuel forward (kg) | fuel energy (kg) | charge-corrected fwd / energy (kg) | Δ corrected | ΔSOC fwd / energy (%-points) | engine off fwd / energy | brakes fwd / energy (kWh) | trace RMSE fwd / energy (km/h) | core time fwd / energy |")
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        for vehicle, flag, name, tol in HYBRID_CASES:
            a = ["--vehicle", moved(work, vehicle), flag, name]
            f = run(binary, work, a, "forward")
            e = run(binary, work, a, "energy")
            cf, ce = corrected(f), corrected(e)
            d = 100.0 * (ce - cf) / cf
            print(f"| {vehicle} | {name} | {f['fuel_kg']:.3f} | {e['fuel_kg']:.3f} | {cf:.3f} / {ce:.3f} | "
                  f"{d:+.2f} % | {f['soc_delta_pct']:+.2f} / {e['soc_delta_pct']:+.2f} | "
                  f"{f['engine_off_pct']:.0f} % / {e['engine_off_pct']:.0f} % | "
                  f"{f['energy_kwh']['brakes']:.2f} / {e['energy_kwh']['brakes']:.2f} | "
                  f"{f['trace_rmse_kmh']:.2f} / {e['trace_rmse_kmh']:.2f} | "
                  f"{f['wall_time_s'] * 1e3:.0f} ms / {e['wall_time_s'] * 1e3:.2f} ms |")
            # The forward hybrid's balance closes within a fraction of a watt-hour a run (its
            # starter draws at the start-of-step speed; the engine component's doc).
            for s, lim in ((f, 1e-5), (e, 1e-6)):
                if s["energy_residual_pct"] > lim:
                    bad.append(f"{vehicle} {name} {s['mode']}: residual {s['energy_residual_pct']} %")
            if abs(d) > tol:
                bad.append(f"{vehicle} {name}: charge-corrected {d:+.2f} % beyond {tol} %")
    for b in bad:
        print("FAIL", b, file=sys.stderr)
    if check and bad:
        sys.exit(1)


if __name__ == "__main__":
    main()
