"""Benchmark the twin against bare MuJoCo stepping: ``python tools/bench.py [--seconds S] [--json]``."""
import argparse
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from pamtwin.cli.bench import main  # noqa: E402

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--json", action="store_true")
    sys.exit(main(ap.parse_args()))
