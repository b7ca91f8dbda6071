"""The cost of calling the engine from Python: the default case's deterministic run and a
1000-sample O-U ensemble, from Python and from the `drillstring` program, each repeated.

    python crates/drillstring-py/bench/overhead.py [--repeat 3] [--samples 1000]

Prints runs per second (deterministic) and sample-steps per second (Monte Carlo) for the whole
call, and the engine's own wall time as both report it. A benchmark, not a test: run it on a
quiet machine and repeat it.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import time

import drillstring as ds

REPO = pathlib.Path(__file__).resolve().parents[3]
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--repeat", type=int, default=3)
parser.add_argument("--samples", type=int, default=1000)
parser.add_argument("--program", default=os.environ.get("DRILLSTRING_BIN", REPO / "target/release/drillstring"))
args = parser.parse_args()


def program(*flags):
    start = time.perf_counter()
    out = subprocess.run([str(args.program), *map(str, flags), "--json"], capture_output=True, text=True, check=True)
    return time.perf_counter() - start, json.loads(out.stdout)


def report(name, python, cli, work, unit):
    """Medians of the whole call and of the engine's wall time, from Python and the program."""
    for who, runs in (("python", python), ("program", cli)):
        total = statistics.median(r[0] for r in runs)
        engine = statistics.median(r[1] for r in runs)
        print(f"{name:<14} {who:<8} call {total:7.3f} s ({work / total:10.4g} {unit}/s)   engine {engine:7.3f} s")


case = ds.Case.default()
ds.simulate(case)  # load the module's code and warm the caches
python, cli = [], []
for _ in range(args.repeat):
    start = time.perf_counter()
    run = ds.simulate(case)
    python.append((time.perf_counter() - start, run.summary["wall_time_s"]))
    total, summary = program("simulate")
    cli.append((total, summary["wall_time_s"]))
report("simulate", python, cli, 1, "runs")

python, cli = [], []
for _ in range(args.repeat):
    start = time.perf_counter()
    mc = ds.monte_carlo(case, process="ou", samples=args.samples, seed=1)
    python.append((time.perf_counter() - start, mc.summary["wall_time_s"]))
    total, summary = program("mc", "--process", "ou", "--samples", args.samples, "--seed", 1, "--quiet")
    cli.append((total, summary["ou"]["wall_time_s"]))
steps = mc.summary["sample_steps_per_s"] * mc.summary["sample_loop_wall_time_s"]
report(f"monte_carlo {args.samples}", python, cli, steps, "sample-steps")
