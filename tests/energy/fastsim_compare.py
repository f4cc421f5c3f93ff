#!/usr/bin/env python3
"""drivelab side by side with NREL's FASTSim 3.1.0 on FASTSim's own 2012 Ford Fusion.

    python3 tests/energy/fastsim_compare.py [BIN] [--check]

Needs `fastsim==3.1.0` importable (CI installs it from PyPI into a virtual environment and
runs this with that environment's python). FASTSim runs its shipped vehicle on its shipped
UDDS and HWFET, as shipped and with its deceleration fuel cut-off (DFCO) enabled; drivelab
imports the same vehicle file (`drivelab import fastsim data/fastsim-source/2012_Ford_Fusion.yaml`)
and runs it in both modes on its own embedded UDDS and HWFET. Prints a Markdown table of fuel,
distance, energy terms and time per run, then where the energy mode's fuel differs from
FASTSim's: the auxiliaries drivelab powers from the vehicle's momentum under fuel cut (FASTSim's
file has DFCO off, so it burns fuel for them), and the launch clutch slip and the engine's
inertia at shifts that FASTSim does not model. --check exits 1 unless the energy mode is
within 3 % of FASTSim (as shipped) on both cycles.

A second table holds FASTSim's 2016 Toyota Prius Two, imported as a P2 hybrid (FASTSim adds the
machine's power to the engine's ahead of one transmission efficiency). It is printed, not held
to a tolerance: drivelab drives it with its own rule-based charge-sustaining controller under
FASTSim's limits, where FASTSim's greedy controller with dynamic SOC buffers runs the engine at
its most efficient power and balances the SOC by repeating the run.
"""
import csv, os, subprocess, sys, tempfile, time, warnings

import fastsim as fsim
import yaml

import drivelab_cli

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
VEHICLE = os.path.join(ROOT, "data", "fastsim-source", "2012_Ford_Fusion.yaml")
HYBRID = os.path.join(ROOT, "data", "fastsim-source", "2016_TOYOTA_Prius_Two.yaml")
LHV = 43.2e6
CYCLES = ["udds", "hwfet"]
KWH = 3.6e6


warnings.filterwarnings("ignore", category=DeprecationWarning)


def walk(veh, cycle, repeats):
    """FASTSim's `SimDrive.walk()` on its shipped `cycle`: the vehicle's result dict and the
    best time of `repeats` runs, s."""
    cyc = fsim.Cycle.from_resource(cycle + ".csv")
    best = None
    for _ in range(repeats):
        sd = fsim.SimDrive(veh, cyc)
        t = time.perf_counter()
        sd.walk()
        dt = time.perf_counter() - t
        best = dt if best is None else min(best, dt)
    return sd.to_dict()["veh"], best


def fastsim_run(cycle, dfco):
    veh = fsim.Vehicle.from_file(VEHICLE)
    if dfco:
        veh.set_dfco_params(True, 0.1, 0.0)
    d, best = walk(veh, cycle, 5)
    fc = d["pt_type"]["Conv"]["fc"]["state"]
    st = d["state"]
    return {
        "fuel_kg": fc["energy_fuel_joules"] / LHV,
        "distance_km": st["dist_meters"] / 1e3,
        "aero": st["energy_drag_joules"] / KWH,
        "rolling": st["energy_rr_joules"] / KWH,
        "brakes": -st["energy_brake_joules"] / KWH,
        "aux": fc["energy_aux_joules"] / KWH,
        "engine": (fc["energy_prop_joules"] + fc["energy_aux_joules"]) / KWH,
        "ms": best * 1e3,
    }


def fastsim_hybrid_run(cycle):
    """FASTSim's Prius as shipped: its controller, and its SOC balance iteration (the run
    repeated from the end SOC until start and end agree)."""
    d, best = walk(fsim.Vehicle.from_file(HYBRID), cycle, 3)
    hev = d["pt_type"]["HEV"]
    return {
        "fuel_kg": hev["fc"]["state"]["energy_fuel_joules"] / LHV,
        "stored_kwh": hev["res"]["state"]["energy_out_chemical_joules"] / KWH,
        "distance_km": d["state"]["dist_meters"] / 1e3,
        "brakes": -d["state"]["energy_brake_joules"] / KWH,
        "ms": best * 1e3,
    }


def drivelab_hybrid_run(binary, work, vehicle, cycle, mode):
    s = drivelab_cli.run(binary, work, ["--vehicle", vehicle, "--cycle", cycle], mode, f"hev-{cycle}-{mode}")
    stored = s["battery_delta_e_kwh"]
    return {
        "fuel_kg": s["fuel_kg"],
        "corrected_kg": s["fuel_kg"] * (1.0 + stored / s["energy_kwh"]["engine_positive"]),
        "stored_kwh": stored,
        "distance_km": s["distance_km"],
        "brakes": s["energy_kwh"]["brakes"],
        "engine_off_pct": s["engine_off_pct"],
        "residual_pct": s["energy_residual_pct"],
        "ms": s["wall_time_s"] * 1e3,
    }


def hybrid_table(binary, work, bad):
    """FASTSim's Prius (a hybrid) side by side: not held to a tolerance (different controllers)."""
    toml = os.path.join(work, "prius.toml")
    subprocess.run([binary, "import", "fastsim", HYBRID, "-o", toml], check=True, cwd=ROOT,
                   stdout=subprocess.DEVNULL)
    print("\nFASTSim's 2016 Toyota Prius Two (HEV), imported as a P2 hybrid; drivelab's fuel also "
          "charge-corrected, m_f·(1 + ΔE_stored/W_engine,+)\n")
    print("| cycle | run | fuel (kg) | charge-corrected (kg) | vs FASTSim | battery energy out (kWh) | distance (km) | brakes (kWh) | engine off | time per run |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for cycle in CYCLES:
        fs = fastsim_hybrid_run(cycle)
        print(f"| {cycle} | FASTSim 3.1.0 (SOC balanced) | {fs['fuel_kg']:.4f} | {fs['fuel_kg']:.4f} | | "
              f"{fs['stored_kwh']:+.4f} | {fs['distance_km']:.3f} | {fs['brakes']:.3f} | | {fs['ms']:.2f} ms |")
        for label, mode in [("drivelab --mode energy (1 s)", "energy"), ("drivelab forward (1 ms)", "forward")]:
            r = drivelab_hybrid_run(binary, work, toml, cycle, mode)
            d = 100.0 * (r["corrected_kg"] - fs["fuel_kg"]) / fs["fuel_kg"]
            print(f"| {cycle} | {label} | {r['fuel_kg']:.4f} | {r['corrected_kg']:.4f} | {d:+.2f} % | "
                  f"{r['stored_kwh']:+.4f} | {r['distance_km']:.3f} | {r['brakes']:.3f} | "
                  f"{r['engine_off_pct']:.0f} % | {r['ms']:.2f} ms |")
            if r["residual_pct"] > 1e-5:
                bad.append(f"prius {cycle} {mode}: residual {r['residual_pct']} %")


def drivelab_run(binary, work, vehicle, cycle, mode):
    name = f"{cycle}-{mode}"
    s = drivelab_cli.run(binary, work, ["--vehicle", vehicle, "--cycle", cycle], mode, name)
    e = s["energy_kwh"]
    r = {
        "fuel_kg": s["fuel_kg"],
        "distance_km": s["distance_km"],
        "aero": e["aero"],
        "rolling": e["rolling"],
        "brakes": e["brakes"] + e["driveline_losses"] - e["gearbox"] - e["clutch"],
        "aux": e["auxiliaries"],
        "engine": e["engine_positive"],
        "clutch": e["clutch"],
        "ms": s["wall_time_s"] * 1e3,
        "out": os.path.join(work, name),
    }
    return r


def aux_under_fuel_cut(out):
    """Auxiliary work (kWh) in the energy-mode steps with the fuel cut."""
    with open(os.path.join(out, "timeseries.csv")) as f:
        rows = list(csv.DictReader(f))
    total, prev = 0.0, None
    for r in rows:
        w = float(r["Aux_Work_J"])
        if prev is not None and float(r["Engine_FuelRate_gps"]) == 0.0:
            total += w - prev
        prev = w
    return total / KWH


def fuel_map_error(out, xs, ys, p_max):
    """The imported map's fuel against FASTSim's curve at the energy mode's own operating
    points (relative): what the map's grid adds."""
    with open(os.path.join(out, "timeseries.csv")) as f:
        rows = list(csv.DictReader(f))
    table = exact = 0.0
    for r in rows[1:]:
        rate = float(r["Engine_FuelRate_gps"])
        if rate == 0.0:
            continue
        p = float(r["Engine_Torque_Nm"]) * float(r["Engine_Speed_rpm"]) * 3.141592653589793 / 30.0
        table += rate
        exact += max(p, 0.0) / interp(xs, ys, p / p_max) / LHV * 1e3
    return table / exact - 1.0


def interp(xs, ys, x):
    x = min(max(x, xs[0]), xs[-1])
    k = max(i for i in range(len(xs) - 1) if xs[i] <= x)
    return ys[k] + (ys[k + 1] - ys[k]) * (x - xs[k]) / (xs[k + 1] - xs[k])


def main():
    binary, check = drivelab_cli.arguments()
    bad = []
    with tempfile.TemporaryDirectory() as work:
        toml = os.path.join(work, "fusion.toml")
        subprocess.run([binary, "import", "fastsim", VEHICLE, "-o", toml], check=True,
                       cwd=ROOT, stdout=subprocess.DEVNULL)
        print(f"FASTSim {fsim.__version__}, its 2012 Ford Fusion; drivelab imports the same file\n")
        print("| cycle | run | fuel (kg) | vs FASTSim | distance (km) | engine out (kWh) | aero / rolling (kWh) | aux (kWh) | time per run |")
        print("|---|---|---|---|---|---|---|---|---|")
        notes = []
        for cycle in CYCLES:
            fs = fastsim_run(cycle, False)
            fs_dfco = fastsim_run(cycle, True)
            fwd = drivelab_run(binary, work, toml, cycle, "forward")
            en = drivelab_run(binary, work, toml, cycle, "energy")
            for label, r in [("FASTSim 3.1.0, as shipped (DFCO off)", fs),
                             ("FASTSim 3.1.0, DFCO on", fs_dfco),
                             ("drivelab --mode energy (1 s)", en),
                             ("drivelab forward (1 ms)", fwd)]:
                d = 100.0 * (r["fuel_kg"] - fs["fuel_kg"]) / fs["fuel_kg"]
                print(f"| {cycle} | {label} | {r['fuel_kg']:.4f} | {d:+.2f} % | {r['distance_km']:.3f} | "
                      f"{r['engine']:.3f} | {r['aero']:.3f} / {r['rolling']:.3f} | {r['aux']:.3f} | {r['ms']:.2f} ms |")
            cut = aux_under_fuel_cut(en["out"])
            # At FASTSim's efficiency for the auxiliary load alone (its converter at 700 W).
            with open(VEHICLE) as f:
                veh = yaml.safe_load(f)
            fcv = veh["pt_type"]["Conv"]["fc"]
            grid = fcv["eff_interp_from_pwr_out"]["data"]
            frac = veh["pwr_aux_base_watts"] / fcv["pwr_out_max_watts"]
            xs, ys = grid["grid"][0], grid["values"]
            eff = interp(xs, ys, frac)
            cut_fuel = cut * KWH / eff / LHV
            extra = en["engine"] - fs["engine"]
            grid_err = fuel_map_error(en["out"], xs, ys, fcv["pwr_out_max_watts"])
            notes.append(
                f"- {cycle}: energy mode {100 * (en['fuel_kg'] / fs['fuel_kg'] - 1):+.2f} %. Under fuel cut drivelab's "
                f"auxiliaries took {cut:.3f} kWh from the vehicle's momentum, which FASTSim (DFCO off) burns "
                f"{cut_fuel * 1e3:.1f} g of fuel for at {eff:.3f} efficiency ({-100 * cut_fuel / fs['fuel_kg']:+.2f} %); "
                f"drivelab's engine delivered {extra:+.3f} kWh more than FASTSim's converter "
                f"({100 * extra / fs['engine']:+.2f} %: launch clutch slip and synchronisation {en['clutch']:.3f} kWh, "
                f"aerodynamic drag {en['aero'] - fs['aero']:+.3f} kWh); the imported map's grid burns "
                f"{100 * grid_err:+.2f} % against FASTSim's curve at the same operating points."
            )
            d = 100.0 * (en["fuel_kg"] - fs["fuel_kg"]) / fs["fuel_kg"]
            if abs(d) > 3.0:
                bad.append(f"{cycle}: energy mode {d:+.2f} % from FASTSim")
        print()
        print("\n".join(notes))
        hybrid_table(binary, work, bad)
    for b in bad:
        print("FAIL", b, file=sys.stderr)
    if check and bad:
        sys.exit(1)


if __name__ == "__main__":
    main()
