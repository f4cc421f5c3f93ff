"""What the comparison scripts share: their command line (`[BIN] [--check]`) and one
`drivelab run` that returns its summary.json."""
import json, os, subprocess, sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def arguments():
    """The drivelab binary (first argument, default target/release/drivelab) and --check."""
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    binary = os.path.abspath(args[0] if args else os.path.join(ROOT, "target/release/drivelab"))
    return binary, "--check" in sys.argv


def run(binary, work, args, mode, name):
    """`drivelab run ARGS --mode MODE` into WORK/NAME; its summary."""
    out = os.path.join(work, name)
    cmd = [binary, "run", "--quiet", "--workspace", os.path.join(work, "ws"), "--out", out,
           "--mode", mode] + args
    subprocess.run(cmd, check=True, cwd=ROOT, stderr=subprocess.DEVNULL)
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)
