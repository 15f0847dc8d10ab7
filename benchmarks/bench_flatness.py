"""Time the forward-flatness test on the schemes of the book and on chains of integrators.

Usage::

    python benchmarks/bench_flatness.py [--repeats 3] [--methods pointwise,dual]
                                        [--timeout 300] [--only CASE ...] [--cpu 0]
    python benchmarks/bench_flatness.py --precision-cost [--cpu 0]

Cases: the Euler scheme of each gallery system (of the extended system, "euler", and of the
plant without its compensator, "euler plant"), its lifted forward scheme ("lifted"), and the
chain of n integrators x_i⁺ = x_i + x_(i+1), x_n⁺ = x_n + u ("chain N"). Each test runs in a
fresh subprocess (sympy's caches and the compiled functions start cold), pinned to one core with
``taskset -c CPU`` when available, ``repeats`` times; the table gives the median wall-clock time
of ``fd.forward_flatness_test`` alone (building the scheme is not timed), the process time, the
verdict, the static verdict and dim Δ_k per step. h and the parameters stay generic. Targets:
at most 2 s for every scheme of the book, at most 10 s for the chain of 20 (default method).

``--precision-cost`` says what the pointwise path would cost in 60-digit mpmath arithmetic (as
Grizzle's test uses), on the slowest scheme of the book (the PVTOL's lifted scheme) and on the
chain of 20: it counts the singular value decompositions and least-squares solves of one
double-precision run by shape, times one 60-digit QR factorization (``mpmath.qr``) and one
60-digit SVD (``mpmath.svd_r``) of each shape, and prints the double-precision time beside the
count times those costs: lower bounds of a 60-digit run, whose linear algebra alone they are.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys

CODE = r"""
import json, sys, time, sympy as sp, fldisc as fd
case, method = sys.argv[1], sys.argv[2]
if case.startswith("chain "):
    n = int(case.split()[1])
    x = sp.symbols(f"x1:{n + 1}", real=True)
    u = sp.Symbol("u", real=True)
    scheme = fd.discrete_system(x, [u], [x[i] + x[i + 1] for i in range(n - 1)] + [x[-1] + u],
                                name=case)
else:
    name, kind = case.split(": ")
    ex = fd.examples.GALLERY[name]()
    step = sp.Symbol("dt" if name == "lander" else "h", positive=True)
    if kind == "euler plant":
        scheme = fd.euler_discretization(ex.system, step)
    else:
        scheme = ex.scheme("euler" if kind == "euler" else "lifted forward", step)
    scheme.chart_form
t, c = time.perf_counter(), time.process_time()
v = fd.forward_flatness_test(scheme, method=method)
dt, dc = time.perf_counter() - t, time.process_time() - c
print(json.dumps({"time": dt, "cpu": dc, "holds": bool(v), "static": bool(v.static),
                  "dims": [s.dim for s in v.steps]}))
"""

GALLERY = ["paper Example 1", "PVTOL", "unicycle", "kinematic car", "cart-pole", "ball and beam",
           "flexible joint", "two tanks", "two masses"]
WITH_COMPENSATOR = ["paper Example 1", "PVTOL", "unicycle", "kinematic car"]
LINEARIZABLE = ["paper Example 1", "PVTOL", "unicycle", "kinematic car", "flexible joint",
                "two tanks", "two masses"]
CPU = "0"

PRECISION = r"""
import collections, json, sys, time, numpy as np, mpmath
calls, svd, lstsq = collections.Counter(), np.linalg.svd, np.linalg.lstsq
def counted(f, kind):
    def g(M, *a, **k):
        calls[(kind,) + np.shape(M)] += 1
        return f(M, *a, **k)
    return g
np.linalg.svd, np.linalg.lstsq = counted(svd, "svd"), counted(lstsq, "lstsq")
""" + CODE.split("t, c = time.perf_counter()")[0] + r"""
t = time.perf_counter()
fd.forward_flatness_test(scheme)
double = time.perf_counter() - t
ctx = mpmath.MPContext()
ctx.dps = 60
rng, qr, svd60 = np.random.default_rng(0), 0.0, 0.0
for (kind, *shape), count in calls.items():
    A = ctx.matrix(rng.uniform(-1, 1, shape).tolist())
    A = A.T if shape[0] < shape[1] else A
    t = time.perf_counter()
    ctx.qr(A)
    qr += count * (time.perf_counter() - t)
    if kind == "svd":
        t = time.perf_counter()
        ctx.svd_r(A, compute_uv=False)
        svd60 += count * (time.perf_counter() - t)
print(json.dumps({"double": double, "calls": sum(calls.values()), "qr": qr, "svd": svd60}))
"""

#: The cases of --precision-cost: the slowest scheme of the book and the chain of 20.
PRECISION_CASES = ("PVTOL: lifted", "chain 20")


def precision_cost() -> None:
    print(f"{'case':20} {'double s':>9} {'calls':>6} {'60-digit QR s':>14} "
          f"{'60-digit SVD s':>15}  (lower bounds: the linear algebra alone)")
    for case in PRECISION_CASES:
        cmd = [sys.executable, "-c", PRECISION, case, "pointwise"]
        if shutil.which("taskset"):
            cmd = ["taskset", "-c", CPU] + cmd
        r = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True)
                       .stdout.strip().splitlines()[-1])
        print(f"{case:20} {r['double']:9.2f} {r['calls']:6d} {r['qr']:14.1f} {r['svd']:15.1f}",
              flush=True)


def main(argv=None) -> None:
    global CPU
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--methods", default="pointwise")
    p.add_argument("--timeout", type=float, default=300.0)
    p.add_argument("--only", nargs="*", default=None)
    p.add_argument("--cpu", default="0")
    p.add_argument("--precision-cost", action="store_true")
    args = p.parse_args(argv)
    CPU = args.cpu
    if args.precision_cost:
        precision_cost()
        return
    methods = args.methods.split(",")
    print(f"{'case':34} {'method':10} {'wall s':>8} {'cpu s':>7}  flat  static  dim Δ_k")
    for case in cases():
        if args.only and not any(o in case for o in args.only):
            continue
        for method in methods:
            if method == "dual" and case.endswith("lifted"):
                continue        # the dual path needs an explicit map
            r = measure(case, method, args.repeats, args.timeout)
            if r is None:
                print(f"{case:34} {method:10} {'> ' + str(int(args.timeout)):>8}")
            elif "error" in r:
                print(f"{case:34} {method:10} error: {r['error'][:60]}")
            else:
                print(f"{case:34} {method:10} {r['time']:8.2f} {r['cpu']:7.2f}  "
                      f"{'yes' if r['holds'] else 'no':4}  {'yes' if r['static'] else 'no':6}  "
                      f"{r['dims']}", flush=True)


if __name__ == "__main__":
    main()
