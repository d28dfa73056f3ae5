#!/usr/bin/env python3
"""Runs a fixed set of pamrig commands on the built-in rig and fingerprints
what they print, so a change of structure can show it changed no behaviour.

    fingerprint.py PAMRIG OUT_DIR            write the outputs and print their SHA-256
    fingerprint.py PAMRIG OUT_DIR --check F  also compare with the fingerprints in F

Fields that depend on the wall clock (simulation speed, real-time settings)
are removed before fingerprinting, and so are the keys added to the outputs
since the fingerprints were taken (ADDED); everything else must be
byte-identical.
"""
import hashlib
import json
import pathlib
import subprocess
import sys

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent.parent
IDEAL = ROOT / "sim" / "plants" / "ideal.toml"
if not IDEAL.exists():
    IDEAL = ROOT / "sim" / "plants" / "default.toml"
MHE4 = ROOT / "sim" / "plants" / "mhe4.toml"
SPREAD = ROOT / "sim" / "spreads" / "default.toml"

# Wall-clock dependent: the run's speed and the scheduling it got.
VOLATILE = {"sim_speed_x", "rt", "wall_s", "elapsed_s", "jobs"}

# Keys `run --json` gained after the fingerprints were taken, with what they
# say: whether the run ended on its own (the signal policy); the duty indexes
# of the duty the valves applied (the built-in rig's PWM), beside the
# command's. A new key goes here with its reason; a changed value of an old
# key is a changed behaviour.
ADDED = {
    "complete",
    "stopped_on_request",
    "aborted",
    "l2_u_applied",
    "l2_du_applied",
    "c_u_applied",
}


def scrub(value):
    if isinstance(value, dict):
        return {k: scrub(v) for k, v in value.items() if k not in VOLATILE and k not in ADDED}
    if isinstance(value, list):
        return [scrub(v) for v in value]
    return value


def run(pamrig, args):
    done = subprocess.run([pamrig, *args], capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"pamrig {' '.join(args)} failed ({done.returncode}):\n{done.stderr}")
    return done.stdout


def canonical_json(text):
    return json.dumps(scrub(json.loads(text)), indent=1, sort_keys=True) + "\n"


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    pamrig, out = sys.argv[1], pathlib.Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    plant = ["--plant", str(IDEAL)]
    cases = {
        "run_sine_diarc": ["run", "--json", "--duration-s", "15", *plant],
        "run_sine_darc": ["run", "--json", "--duration-s", "15", "--controller", "darc", *plant],
        "run_step": ["run", "--json", "--duration-s", "10", "--trajectory", "step", *plant],
        "run_mhe4_5s": ["run", "--json", "--duration-s", "15", "--period-s", "5",
                        "--plant", str(MHE4)],
    }
    outputs = {}
    for name, args in cases.items():
        outputs[name] = canonical_json(run(pamrig, args))
    nominal = out / "calibrated.toml"
    run(pamrig, ["calibrate", *plant, "--out", str(nominal)])
    outputs["calibrated_nominal"] = nominal.read_text()
    outputs["run_calibrated"] = canonical_json(
        run(pamrig, ["run", "--json", "--duration-s", "15", "--nominal", str(nominal), *plant]))
    camp = out / "campaign"
    if camp.exists():
        for p in sorted(camp.rglob("*"), reverse=True):
            p.unlink() if p.is_file() else p.rmdir()
        camp.rmdir()
    run(pamrig, ["campaign", "--plants", "16", "--seed", "1", "--duration-s", "15",
                 "--base", str(IDEAL), "--spread", str(SPREAD), "--no-figures",
                 "--out", str(camp)])
    outputs["campaign_summary"] = canonical_json((camp / "summary.json").read_text())
    # JSON lines, one entry each.
    outputs["node_info"] = "".join(
        canonical_json(line) for line in run(pamrig, ["node", "info", "--json"]).splitlines())

    sums = {}
    for name, text in outputs.items():
        # The checkout's own path (a calibration's provenance names its plant file).
        text = text.replace(str(ROOT), "ROOT")
        (out / f"{name}.out").write_text(text)
        sums[name] = hashlib.sha256(text.encode()).hexdigest()
    listing = "".join(f"{h}  {n}\n" for n, h in sums.items())
    sys.stdout.write(listing)
    if len(sys.argv) == 5 and sys.argv[3] == "--check":
        expected = {}
        for line in pathlib.Path(sys.argv[4]).read_text().splitlines():
            if line.strip() and not line.startswith("#"):
                h, n = line.split()
                expected[n] = h
        bad = [n for n in sums if expected.get(n) != sums[n]]
        missing = [n for n in expected if n not in sums]
        if bad or missing:
            sys.exit(f"outputs differ from the fingerprints: {bad + missing} (see {out})")
        print("every output matches its fingerprint")


if __name__ == "__main__":
    main()
