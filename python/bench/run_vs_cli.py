"""A run from Python against the CLI's in-process run of the same scenario, in alternating
rounds on one machine: the median wall time of each and their ratio.

    target/py/bin/python python/bench/run_vs_cli.py [SCENARIO ...] [--rounds N]

Four timings per scenario and round:
  cli      `orchestrator run SCENARIO --in-process --no-record --quiet`, the whole process;
  python   `pac_cosim.run(Scenario.load(SCENARIO))` in this interpreter (what a notebook pays);
  native   the same run through `pac_cosim._native.run`, without making the DataFrame;
  fresh    a new interpreter that imports pac_cosim and makes that call (process for process).
The machine's state is printed first: a socketpair ping-pong between two processes for 1 s
(round trips/s; this project's notes call ~60-80 k fast and ~13-15 k loaded).
"""

import argparse
import os
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pac_cosim as pc

REPO = Path(__file__).resolve().parents[2]


def ping_pong(seconds=1.0):
    a, b = socket.socketpair()
    pid = os.fork()
    if pid == 0:
        a.close()
        while True:
            m = b.recv(1)
            if not m:
                os._exit(0)
            b.send(m)
    b.close()
    n, end = 0, time.monotonic() + seconds
    while time.monotonic() < end:
        a.send(b"x")
        a.recv(1)
        n += 1
    a.close()
    os.waitpid(pid, 0)
    return n / seconds


def timed(f):
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenarios", nargs="*", default=["scenarios/paper.toml", "scenarios/fe-active-300kmh.toml"])
    p.add_argument("--rounds", type=int, default=7)
    args = p.parse_args()
    orchestrator = pc.bin_dir() / "orchestrator"
    print(f"machine: ping-pong {ping_pong():,.0f} round trips/s before")
    fresh_code = "import sys, pac_cosim as pc; pc.run(pc.Scenario.load(sys.argv[1]), progress=False)"
    for name in args.scenarios:
        path = str((REPO / name) if not os.path.isabs(name) else name)
        cli = lambda: subprocess.run(
            [str(orchestrator), "run", path, "--in-process", "--no-record", "--quiet"], check=True
        )
        python = lambda: pc.run(pc.Scenario.load(path), progress=False)
        native = lambda: pc._native.run(pc.Scenario.load(path), "in-process")
        fresh = lambda: subprocess.run([sys.executable, "-c", fresh_code, path], check=True)
        python()  # the first call pays for loading the FE line cache and page faults
        times = {"cli": [], "python": [], "native": [], "fresh": []}
        for _ in range(args.rounds):
            for what, f in (("cli", cli), ("python", python), ("native", native), ("fresh", fresh)):
                times[what].append(timed(f))
        med = {k: statistics.median(v) for k, v in times.items()}
        print(f"{name}: median of {args.rounds} rounds (min-max)")
        for k, v in times.items():
            print(f"  {k:<7} {med[k]:.3f} s ({min(v):.3f}-{max(v):.3f})")
        print(
            f"  python / cli = {med['python'] / med['cli']:.3f}, python / native = "
            f"{med['python'] / med['native']:.3f}, fresh / cli = {med['fresh'] / med['cli']:.3f}"
        )
    print(f"machine: ping-pong {ping_pong():,.0f} round trips/s after")


if __name__ == "__main__":
    main()
