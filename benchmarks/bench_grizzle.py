"""Time Grizzle's test on the paper's Euler scheme and on the lifted (FL) scheme.

Usage: python benchmarks/bench_grizzle.py [repeats]

Each test runs in a fresh subprocess (so sympy's caches start cold), ``repeats`` times; the table
gives the median and the range of the wall-clock times, and the verdicts. Targets (issue): Euler
under 10 s, lifted under 60 s, on one core.
"""

import statistics
import subprocess
import sys

CODE = """
import time, sympy as sp, fldisc as fd
ex = fd.examples.paper_example()
h = sp.Symbol('h', positive=True)
scheme = (fd.euler_discretization(ex.extended, h) if '{which}' == 'euler' else
          fd.fl_discretization(ex.extended, ex.linearization, fd.forward_euler_map(), h))
t = time.perf_counter()
verdict = fd.grizzle_test(scheme, at=ex.x0)
print(time.perf_counter() - t, bool(verdict))
"""


def run(which: str) -> tuple[float, bool]:
    out = subprocess.run([sys.executable, "-c", CODE.format(which=which)], capture_output=True,
                         text=True, check=True).stdout.split()
    return float(out[0]), out[1] == "True"


def main(repeats: int = 3) -> None:
    print(f"{'scheme':<10} {'median [s]':>11} {'min [s]':>9} {'max [s]':>9}  verdict")
    for which in ("euler", "lifted"):
        results = [run(which) for _ in range(repeats)]
        times = [t for t, _ in results]
        print(f"{which:<10} {statistics.median(times):>11.2f} {min(times):>9.2f} {max(times):>9.2f}  "
              f"{'linearizable' if results[0][1] else 'not linearizable'}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
