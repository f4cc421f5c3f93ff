#!/usr/bin/env python3
"""The robustness probe of the command line: bad files, flags and combinations, as a user or a
script might give them, each run once against the binary.

    python3 tests/security/probe_cli.py target/release/drivelab

An input is handled **cleanly** when drivelab either refuses it (exit 2, a one-line `error:`
naming what is wrong, nothing written) or runs it (exit 0, a summary.json with only finite
numbers) — within 60 s. It is a **defect** when drivelab panics, dies of a signal, hangs, exits
otherwise, writes outside its output folder, or leaves a non-finite number in a result. Prints
one line per defect and the counts; exit 1 if any defect. Python's standard library only.
"""
import json
import math
import os
import re
import subprocess
import sys
import tempfile

BIN = os.path.abspath(sys.argv[1])
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PRESET = open(os.path.join(ROOT, "data/presets/city-bus.toml")).read()
SHORT = "time_s,speed_kmh\n0,0\n2,0\n20,40\n30,40\n40,0\n45,0\n"

work = tempfile.mkdtemp(prefix="drivelab-probe-")
ws = os.path.join(work, "ws")
cases = []


def f(name, text):
    p = os.path.join(work, name)
    with open(p, "w") as fh:
        fh.write(text)
    return p


def case(label, args):
    cases.append((label, args))


short = f("short.csv", SHORT)
run = ["run", "--quiet", "--cycle", short]

# Flags with values out of range or not numbers.
for flag, values in {
    "--step-ms": ["0", "-1", "1e-9", "1e9", "nan", "inf", "x"],
    "--record-hz": ["0", "-5", "1e9", "nan", "0.0001"],
    "--payload-kg": ["-1e9", "1e12", "nan"],
}.items():
    for v in values:
        case(f"{flag} {v}", run + [flag, v])
for scen, extra in [
    ("cruise", ["--duration-s", "1e12"]), ("cruise", ["--speed-kmh", "1e300"]),
    ("cruise", ["--speed-kmh", "-5"]), ("cruise", ["--grade-pct", "1e3"]),
    ("wot", ["--pedal-pct", "200"]), ("wot", ["--pedal-pct", "-1"]),
    ("wot", ["--duration-s", "-1"]), ("coastdown", ["--from-kmh", "10", "--to-kmh", "80"]),
    ("stall", []), ("gradeability", ["--max-slip-s", "0"]), ("nonsense", []),
]:
    case(f"--scenario {scen} {' '.join(extra)}", ["run", "--quiet", "--scenario", scen] + extra)
# Overrides and faults.
for o in ["Gearbox_Gear_1=7", "Gearbox_Gear_1=1e300", "Vehicle_Speed_kmh=1e300",
          "Road_Grade_pct=30", "Road_Grade_pct=-80", "No_Such_Signal=1", "Engine_Speed_rpm=nan",
          "EngineCmd_Torque_Nm=-1e9", "=", "Road_Grade_pct"]:
    case(f"--override {o}", run + ["--override", o])
for fl in ["scale:Vehicle_Speed_kmh=1e300", "soc_bias_pct=1e9", "junk", "scale:=1"]:
    case(f"--fault {fl}", run + ["--fault", fl])
# Files that are not what they claim.
os.makedirs(os.path.join(work, "adir"), exist_ok=True)
for what, path in [("missing", os.path.join(work, "missing.csv")), ("a folder", os.path.join(work, "adir")),
                   ("/dev/zero", "/dev/zero"), ("/dev/null", "/dev/null"),
                   ("binary", f("bin.csv", "\x00\x01\x02" * 100))]:
    case(f"--cycle {what}", ["run", "--quiet", "--cycle", path])
    case(f"--vehicle {what}", ["run", "--quiet", "--cycle", short, "--vehicle", path])
case("--cycle and --mission", run + ["--mission", "urban_delivery"])
# The energy mode: bad steps, scenarios it does not drive, grades far beyond any road.
energy = run + ["--mode", "energy"]
for v in ["0", "-1", "1e-9", "1e9", "nan", "inf", "20000"]:
    case(f"--mode energy --step-ms {v}", energy + ["--step-ms", v])
for extra in [["--scenario", "wot"], ["--record", "all"], ["--override", "Road_Grade_pct=2"],
              ["--vehicle", "hybrid-truck"], ["--vehicle", "city-bus-at"], ["--mission", "long_haul", "--vehicle", "long-haul-40t"]]:
    case(f"--mode energy {' '.join(extra)}", energy + extra)
case("--mode fast", run + ["--mode", "fast"])
for g in ["60", "-60", "1e6", "nan"]:
    steep = f(f"steep{g}.csv", f"time_s,speed_kmh,grade_pct\n0,0,{g}\n20,40,{g}\n60,40,{g}\n")
    case(f"--mode energy grade {g} %", ["run", "--quiet", "--mode", "energy", "--cycle", steep])
    case(f"--mode energy hybrid grade {g} %",
         ["run", "--quiet", "--mode", "energy", "--vehicle", "hybrid-truck", "--cycle", steep])
# FASTSim vehicle files that are not what they claim.
FUSION = open(os.path.join(ROOT, "data/fastsim-source/2012_Ford_Fusion.yaml")).read()
PRIUS = open(os.path.join(ROOT, "data/fastsim-source/2016_TOYOTA_Prius_Two.yaml")).read()
for name, text in {
    "HEV without machine": FUSION.replace("  Conv:", "  HEV:", 1), "BEV": FUSION.replace("  Conv:", "  BEV:", 1),
    "HEV thermal battery": PRIUS.replace("Constant: 0.98", "CRateTemperature: 0.98", 1),
    "HEV SOC window upside down": PRIUS.replace("min_soc: 0.25", "min_soc: 0.99", 1),
    "HEV machine power 0": PRIUS.replace("pwr_out_max_watts: 53000.0", "pwr_out_max_watts: 0.0", 1), "no mass": FUSION.replace("mass_kilograms: 1644.2724500334996", "mass_kilograms: ~"),
    "negative power": FUSION.replace("pwr_out_max_watts: 130500.0", "pwr_out_max_watts: -1.0", 1),
    "efficiency 0": FUSION.replace("- 0.1\n", "- 0.0\n", 1), "truncated": FUSION[: len(FUSION) // 3], "not yaml": "{{{[",
}.items():
    path = f(re.sub(r"\W", "_", name) + ".yaml", text)
    case(f"fastsim: {name}", ["import", "fastsim", path, "-o", os.path.join(work, "imported.toml")])
    case(f"fastsim run: {name}", run + ["--mode", "energy", "--vehicle", path])
# Drive cycles.
for name, text in {
    "empty": "", "header only": "time_s,speed_kmh\n", "one row": "time_s,speed_kmh\n0,0\n",
    "time backwards": "time_s,speed_kmh\n0,0\n10,5\n5,5\n",
    "negative speed": "time_s,speed_kmh\n0,0\n10,-20\n20,0\n",
    "nan speed": "time_s,speed_kmh\n0,0\n10,nan\n20,0\n",
    "huge speed": "time_s,speed_kmh\n0,0\n10,1e300\n20,0\n",
    "ends at 1e9 s": "time_s,speed_kmh\n0,0\n1e9,0\n",
    "ends at 1e300 s": "time_s,speed_kmh\n0,0\n1e300,0\n",
    "unknown column": "time_s,speed_kmh,grade\n0,0,0\n10,5,0\n",
    "duplicate column": "time_s,speed_kmh,speed_kmh\n0,0,0\n10,5,5\n",
    "text cell": "time_s,speed_kmh\n0,0\n10,fast\n",
    "ragged": "time_s,speed_kmh\n0,0\n10\n",
    "grade 1e3": "time_s,speed_kmh,grade_pct\n0,0,0\n20,20,1000\n40,0,0\n",
}.items():
    case(f"cycle: {name}", ["run", "--quiet", "--cycle", f(re.sub(r"\W", "_", name) + ".csv", text)])
# Vehicle files: each number of the city bus set to values no vehicle has, and broken syntax.
for preset in ["city-bus", "city-bus-at6", "hybrid-truck"]:
    text = open(os.path.join(ROOT, f"data/presets/{preset}.toml")).read()
    numbers = [(m.start(1), m.end(1), m.group(0)) for m in re.finditer(r"^\w+ = (-?[0-9.e+-]+)", text, re.M)]
    for k, (a, b, line) in enumerate(numbers):
        for v in ["1e300", "-1e300", "1e-300", "nan"]:
            name = f"{preset}-{k}-{v}.toml"
            case(f"{preset}: {line.split(' =')[0]} = {v}", run + ["--vehicle", f(name, text[:a] + v + text[b:])])
for name, text in {
    "truncated": PRESET[: len(PRESET) // 2], "name ../../x": PRESET.replace('name = "city-bus"', 'name = "../../x"', 1),
    "name empty": PRESET.replace('name = "city-bus"', 'name = ""', 1),
    "ascending ratios": PRESET.replace("ratios = [3.4, 2.6, 2.1, 1.5, 1.2, 1.0]", "ratios = [1.0, 1.2, 1.5, 2.1, 2.6, 3.4]", 1),
    "pedal 200 %": PRESET.replace("pedal_pct = [0.0, 100.0]", "pedal_pct = [0.0, 200.0]", 1),
    "unknown key": PRESET + "\n[chassis_extra]\nx = 1\n", "not toml": "{{{",
}.items():
    case(f"vehicle: {name}", run + ["--vehicle", f(re.sub(r"\W", "_", name) + ".toml", text)])
# Identification (`drivelab identify`): bad measured traces and fit files, in the energy mode
# (fast) and the forward mode, over a 45 s trace.
MEAS = "time_s,speed_kmh,fuel_rate_gps\n0,0,0.5\n2,0,0.5\n20,40,4\n30,40,3\n40,0,0.2\n45,0,0.5\n"
FIT = """[run]
vehicle = "city-bus"
mode = "{mode}"
[measurement]
file = "{file}"
fuel_rate = "fuel_rate_gps"
[fit]
max_evaluations = 8
[[parameter]]
path = "{path}"
min = {lo}
max = {hi}
"""
good = f("meas.csv", MEAS)
for name, text in {
    "empty": "", "header only": "time_s,speed_kmh,fuel_rate_gps\n",
    "nan fuel": MEAS.replace("0,0,0.5", "0,0,nan", 1), "fuel 1e300": MEAS.replace("20,40,4", "20,40,1e300"),
    "speed 1e300": MEAS.replace("20,40,4", "20,1e300,4"), "negative speed": MEAS.replace("20,40,4", "20,-40,4"),
    "time backwards": MEAS.replace("30,40,3", "1,40,3"), "text cell": MEAS.replace("20,40,4", "20,fast,4"),
    "constant fuel": "time_s,speed_kmh,fuel_rate_gps\n0,0,1\n20,40,1\n45,0,1\n",
}.items():
    m = f("meas_" + re.sub(r"\W", "_", name) + ".csv", text)
    fit = f("fit_" + re.sub(r"\W", "_", name) + ".toml", FIT.format(mode="energy", file=m, path="chassis.mass_kg", lo=8000, hi=20000))
    case(f"identify measurement: {name}", ["identify", "--quiet", fit])
for mode in ["energy", "forward"]:
    for path, lo, hi in [("chassis.mass_kg", 8000, 20000), ("chassis.mass_kg", -1e300, 1e300),
                         ("chassis.mass_kg", 0, 1e12), ("chassis.cda_m2", -5, 10), ("name", 0, 1),
                         ("gearbox.ratios[*]", 0, 10), ("gearbox.ratios[99]", 0, 10), ("chassis.nothing", 0, 1),
                         ("gearbox.ratios[0]", 1e-300, 1e300), ("engine.inertia_kgm2", 0, 1e9)]:
        stem = re.sub(r"\W", "_", f"{mode}_{path}_{lo}")
        fit = f(f"fit_{stem}.toml", FIT.format(mode=mode, file=good, path=path, lo=lo, hi=hi))
        case(f"identify {mode}: {path} in {lo} … {hi}", ["identify", "--quiet", fit])
case("identify: not toml", ["identify", f("fit_bad.toml", "{{{")])
case("identify: no file", ["identify", os.path.join(work, "nothing.toml")])
# Optimisation (`drivelab optimize`): bad objectives, constraints, parameters and trajectories,
# each with a small budget on a 5 s WOT run or a 1 s scripted launch.
OPT = """[run]
vehicle = "city-bus"
scenario = "{scenario}"
{run}
[objective]
{objective}
{constraint}
[optimizer]
method = "{method}"
max_evaluations = 12
{parameter}
"""
WOT = 'from_kmh = 20\nduration_s = 5'
P = '[[parameter]]\npath = "{path}"\nmin = {lo}\nmax = {hi}'
T = '[[trajectory]]\ninput = "{input}"\nend_s = {end}\nknots = {knots}\nmin = {lo}\nmax = {hi}'
for method in ["annealing", "nelder-mead", "particle-swarm", "gradient"]:
    for label, scenario, run, objective, constraint, parameter in [
        ("upshift", "wot", WOT, 'maximize = "final(Vehicle_Distance_m)"', "", P.format(path="tcu.upshift_rpm", lo=1300, hi=2700)),
        ("huge bounds", "wot", WOT, 'maximize = "distance_km"', "", P.format(path="chassis.mass_kg", lo=-1e300, hi=1e300)),
        ("unknown key", "wot", WOT, 'minimize = "fuel_kgg"', "", P.format(path="chassis.cda_m2", lo=1, hi=9)),
        ("unknown signal", "wot", WOT, 'minimize = "max(Nothing)"', "", P.format(path="chassis.cda_m2", lo=1, hi=9)),
        ("bad path", "wot", WOT, 'minimize = "fuel_kg"', "", P.format(path="chassis.nothing", lo=0, hi=1)),
        ("nan constraint", "wot", WOT, 'minimize = "fuel_kg"', '[[constraint]]\nmetric = "distance_km"\nmin = nan', P.format(path="chassis.cda_m2", lo=1, hi=9)),
        ("launch", "scripted", "", 'maximize = "final(Vehicle_Distance_m)"', '[[constraint]]\nmetric = "energy_kwh.clutch"\nmax = 0.001', T.format(input="clutch_pct", end=1, knots=5, lo=0, hi=100)),
        ("launch gear", "scripted", "", 'maximize = "distance_km"', "", T.format(input="gear", end=1, knots=3, lo=-50, hi=50)),
        ("launch huge", "scripted", "", 'maximize = "distance_km"', "", T.format(input="accel_pct", end=1e300, knots=3, lo=-1e300, hi=1e300)),
        ("launch 1000 knots", "scripted", "", 'maximize = "distance_km"', "", T.format(input="accel_pct", end=1, knots=1000, lo=0, hi=100)),
        ("trajectory on wot", "wot", WOT, 'maximize = "distance_km"', "", T.format(input="accel_pct", end=1, knots=3, lo=0, hi=100)),
    ]:
        opt = f(f"opt_{method}_{re.sub(r'[^a-z0-9]', '_', label)}.toml", OPT.format(
            scenario=scenario, run=run, objective=objective, constraint=constraint, method=method, parameter=parameter))
        case(f"optimize {method}: {label}", ["optimize", "--quiet", opt])
case("optimize: not toml", ["optimize", f("opt_bad.toml", "{{{")])
case("optimize: --method", ["optimize", opt, "--method", "x"])
case("optimize: --starts 0", ["optimize", opt, "--starts", "0"])
# MDF4 export of broken run folders: none, no trace, a trace of garbage, no vehicle file.
broken = os.path.join(work, "broken")
os.makedirs(broken, exist_ok=True)
for label, files in [
    ("empty folder", {}),
    ("summary only", {"summary.json": "{}"}),
    ("bad trace", {"summary.json": "{}", "timeseries.csv": "time_s,x\n0,nan\n1,2,3\n", "vehicle.toml": PRESET}),
    ("no vehicle", {"summary.json": "{}", "timeseries.csv": "time_s,Vehicle_Speed_kmh\n0,0\n1,1\n"}),
    ("bad vehicle", {"summary.json": "{}", "timeseries.csv": "time_s,Vehicle_Speed_kmh\n0,0\n", "vehicle.toml": "[chassis]\nmass_kg = -1\n"}),
]:
    d = os.path.join(broken, re.sub(r"[^a-z]", "_", label))
    os.makedirs(d, exist_ok=True)
    for name, text in files.items():
        with open(os.path.join(d, name), "w") as fh:
            fh.write(text)
    case(f"export mdf4: {label}", ["export", "mdf4", d])
case("export: unknown format", ["export", "mdf3", work])
case("export mdf4: out in a missing folder", ["export", "mdf4", broken, "-o", "/nonexistent/dir/x.mf4"])
# Other commands.
for args in [["check", "/dev/zero"], ["compare", work, work], ["report", os.path.join(work, "adir")],
             ["verify", work, work], ["import", "vecto", "/etc/passwd"], ["fmu", "--library", "/etc/passwd"],
             ["hils", "--cycle", short], ["whtc", "--cycle", f("w.csv", "x\n")], ["list", "nothing"]]:
    case(" ".join(args[:2]), args)

clean, defects = 0, []
for label, args in cases:
    out = os.path.join(work, "out", str(len(defects) + clean))
    cmd = [BIN] + args + (["--out", out] if args[0] == "run" else [])
    env = dict(os.environ, DRIVELAB_WORKSPACE=ws, RUST_BACKTRACE="0")
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=work, env=env)
    except subprocess.TimeoutExpired:
        defects.append((label, "hung (over 60 s)"))
        continue
    err = p.stderr
    why = None
    if "panicked" in err or p.returncode < 0 or p.returncode not in (0, 2):
        why = f"exit {p.returncode}: {err.strip()[-300:]}"
    elif p.returncode == 2 and not err.strip().startswith("error"):
        why = f"exit 2 without an error line: {err.strip()[:200]}"
    elif p.returncode == 0 and args[0] == "run":
        try:
            text = open(os.path.join(out, "summary.json")).read()
            bad = [w for w in ("NaN", "Infinity") if w in text]
            if bad:
                why = f"summary.json holds {bad[0]}"
        except OSError as e:
            why = f"exit 0 but no summary.json ({e})"
    if os.path.exists(os.path.join(os.path.dirname(work), "x")):
        why = "wrote outside the workspace"
    if why:
        defects.append((label, why))
    else:
        clean += 1

for label, why in defects:
    print(f"DEFECT {label}: {why}")
print(f"probe: {len(cases)} inputs tried, {clean} handled cleanly, {len(defects)} defects")
sys.exit(1 if defects else 0)
