"""Foundation figures: `graspkit --help` start-up time (target < 1 s) and `graspkit demo` wall time
(target < 2 min). Run: .venv/bin/python benchmarks/foundation_cli.py [--demo]"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EXE = Path(sys.executable).with_name("graspkit")


def timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--demo", action="store_true", help="also time one full `graspkit demo`")
    args = ap.parse_args()
    timed([str(EXE), "--help"])  # warm the file cache
    helps = [timed([str(EXE), "--help"]) for _ in range(args.runs)]
    result = {"machine": f"{platform.machine()}, {os.cpu_count()} cores", "help_s_median": statistics.median(helps),
              "help_s_max": max(helps)}
    if args.demo:
        out = Path(tempfile.mkdtemp())
        try:
            result["demo_s"] = timed([str(EXE), "--quiet", "demo", "--out", str(out)])
        finally:
            shutil.rmtree(out)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
