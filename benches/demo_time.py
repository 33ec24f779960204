"""The wall time of ``cre demo``, the main job on the built-in example, end to end.

    python benches/demo_time.py           # the full demo (its goal: under 3 minutes)
    python benches/demo_time.py --quick   # cre demo --quick

Prints a Markdown table with the time of each run (three by default, in fresh
processes) and their median.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="cre demo --quick")
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args(argv)
    times = []
    for _ in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "cre.cli", "demo", "-o", f"{tmp}/demo"]
            t0 = time.perf_counter()
            subprocess.run(
                cmd + (["--quick"] if args.quick else []), check=True, capture_output=True
            )
            times.append(time.perf_counter() - t0)
    print("| command | runs | seconds, each | median |")
    print("|---|---|---|---|")
    label = "cre demo" + (" --quick" if args.quick else "")
    each = ", ".join(f"{t:.1f}" for t in times)
    print(f"| `{label}` | {len(times)} | {each} | {statistics.median(times):.1f} |")


if __name__ == "__main__":
    main()
