"""SHA-256 of the ``/pam/sample`` values of every bundled scenario.

Each scenario runs through the command line (``pamtwin run NAME``) into a
temporary MCAP; the samples are decoded and their floats hashed in the
order of the log contract's fields (required, then optional, absent ones
skipped), as little-endian doubles.  A change of encoding alone (JSON
layout, compression, chunking) leaves the hash as it is; a change of any
value changes it.  Use it to show that a refactoring preserves behaviour
bit for bit::

    python tools/hash_scenarios.py > before.txt
    ... change the code ...
    python tools/hash_scenarios.py | diff before.txt -

``--profile ideal`` runs every scenario on the ideal parameter profile, the
twin before the bench's non-idealities, with the GPC reading its error in
radians (``controller.gpc_error_units=rad`` on the closed-loop scenarios).
``--as-measured`` also restores the controller settings the ideal twin's
hashes were taken with before the shipped defaults became the paper's
design read consistently (the pressure-reference feedforward on, a design
payload of 2 kg where the scenario names none): with it the ideal profile's
hashes are those of that twin, bit for bit; without it they change exactly
where those defaults act.

Another robot's hash covers its per-joint and per-muscle topics the same way.
A Delta scenario's hash covers its plate topic ``/pam/plate`` too (each
message's fields in the order written, topics in name order after
``/pam/sample``); it runs on its own parameter file whatever ``--profile``
says (the Delta's default profile).

The decoder here uses the ``mcap`` package directly, not pamtwin's reader,
so that it does not move when pamtwin does.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import pathlib
import struct
import subprocess
import sys
import tempfile

# The field order of the run-log contract (docs/log-format.md).
FIELDS = ("t_s", "angle_rad", "velocity_rad_s", "angle_ref_rad", "p1_pa", "p2_pa", "p1_ref_pa", "p2_ref_pa",
          "u1_v", "u2_v", "f1_n", "f2_n", "payload_kg", "s1_m", "s2_m", "tau_ref_nm", "tau_ext_nm", "gap")


#: A robot's topics beside ``/pam/sample`` whose values the hash covers: its joints and muscles (the log
#: contract's version 2).
JOINT_TOPICS = ("/pam/joint/", "/pam/muscle/")
#: The Delta's: those and its plate.
DELTA_TOPICS = (*JOINT_TOPICS, "/pam/plate")


def sample_hash(path: str, extension: bool | tuple = False) -> tuple[str, int]:
    """(hex SHA-256, number of samples) of the ``/pam/sample`` values in ``path``.

    With ``extension`` the values of the Delta's topics (:data:`DELTA_TOPICS`, or the topic prefixes given)
    follow, topic by topic."""
    prefixes = extension if isinstance(extension, tuple) else DELTA_TOPICS
    from mcap.reader import make_reader
    h = hashlib.sha256()
    n = 0
    other: dict[str, list] = {}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            if channel.topic != "/pam/sample":
                if extension and channel.topic.startswith(prefixes):
                    other.setdefault(channel.topic, []).append((message.log_time, message.data))
                continue
            smp = json.loads(message.data)
            for k in FIELDS:
                if k in smp and smp[k] is not None:
                    h.update(k.encode())
                    h.update(struct.pack("<d", float(smp[k])))
            h.update(struct.pack("<q", message.log_time))
            n += 1
    for topic in sorted(other):
        h.update(topic.encode())
        for log_time, data in other[topic]:
            for k, v in json.loads(data).items():
                if v is not None:
                    h.update(k.encode())
                    h.update(struct.pack("<d", float(v)))
            h.update(struct.pack("<q", log_time))
    return h.hexdigest(), n


def bundled() -> dict[str, tuple[str, str]]:
    """Bundled scenario names and their (robot, kind)."""
    out = subprocess.run([sys.executable, "-m", "pamtwin", "scenarios", "--json"], check=True, capture_output=True,
                         text=True)
    return {s["name"]: (s.get("robot", "testbed"), s["kind"]) for s in json.loads(out.stdout)}


def scenario_controller(name: str) -> dict:
    """The ``controller:`` mapping of a bundled scenario's file, as written."""
    import yaml
    from pamtwin.run.scenario import bundled as files
    return (yaml.safe_load(pathlib.Path(files()[name]).read_text()) or {}).get("controller", {}) or {}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", help="bundled names (default: all)")
    ap.add_argument("--profile", choices=("bench", "ideal"), help="parameter profile (default: the scenario's own)")
    ap.add_argument("--as-measured", action="store_true",
                    help="with --profile ideal: the controller settings its hashes were taken with (module docstring)")
    args = ap.parse_args(argv)
    extra = ["--profile", args.profile] if args.profile else []
    kinds = bundled()
    names = args.scenarios or list(kinds)
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            out = os.path.join(tmp, f"{name}.mcap")
            robot, kind = kinds.get(name, ("testbed", ""))
            rad = ["--set", "controller.gpc_error_units=rad"] if args.profile == "ideal" and kind == "closed-loop" \
                and robot == "testbed" else []
            if rad and args.as_measured:
                rad += ["--set", "controller.pressure_feedforward=true"]
                if "nominal_payload_kg" not in scenario_controller(name):
                    rad += ["--set", "controller.nominal_payload_kg=2.0"]
            profile = extra if robot == "testbed" else []
            r = subprocess.run([sys.executable, "-m", "pamtwin", "run", name, "-o", out, "--no-progress", *profile,
                                *rad], capture_output=True, text=True)
            if not os.path.exists(out):
                print(f"{name:20s} no log (exit {r.returncode}): {r.stderr.strip()}")
                continue
            digest, n = sample_hash(out, extension=True if robot == "delta" else
                                    (JOINT_TOPICS if robot != "testbed" else False))
            print(f"{name:20s} {n:7d} {digest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
