"""Time Grizzle's test on every gallery system, for its Euler and its lifted forward scheme.

Usage::

    python benchmarks/bench_grizzle.py [--repeats 3] [--methods pointwise,symbolic]
                                       [--timeout 600] [--only NAME ...] [--chains 2-10] [--cpu 0]

Each test runs in a fresh subprocess (so sympy's caches start cold), pinned to one core with
``taskset -c CPU`` (default 0) when it is available, ``repeats`` times; the table gives the median wall-clock
time of ``fd.grizzle_test`` alone (building the scheme is not timed), the verdict and the number
of steps. h stays symbolic (a positive Symbol named h, or dt for the lander, whose altitude is
called h); the parameters stay generic. A run that exceeds ``timeout`` seconds is reported as
"> timeout". The target: at most 10 s for every system with the default
(pointwise) method. With both methods the last column says whether they agree (verdict, the
dimensions at every step and the failing pair).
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
name, kind, method = sys.argv[1], sys.argv[2], sys.argv[3]
if name.startswith("curved chain "):
    ex = fd.examples.curved_chain(int(name.split()[-1]))
else:
    ex = fd.examples.GALLERY[name]()
step = sp.Symbol("dt" if name == "lander" else "h", positive=True)
scheme = ex.scheme(kind, step)
t, c = time.perf_counter(), time.process_time()
v = fd.grizzle_test(scheme, method=method)
dt, dc = time.perf_counter() - t, time.process_time() - c
sig = [(s.dim, s.dim_sum, s.dim_intersection, s.dim_next,
        None if s.involutive is None else bool(s.involutive)) for s in v.steps]
w = v.witness
wit = None if w is None else [w.kind, w.step, list(w.pair) or w.dim]
print(json.dumps({"time": dt, "cpu": dc, "holds": bool(v), "steps": len(v.steps), "sig": sig, "witness": wit}))
"""

LINEARIZABLE = ["paper Example 1", "PVTOL", "unicycle", "kinematic car", "flexible joint", "two-link arm",
                "two tanks", "lander", "two masses", "exp-sqrt chain"]
EULER_ONLY = ["cart-pole", "ball and beam"]


CPU = "0"


def run(name: str, kind: str, method: str, timeout: float) -> dict | None:
    cmd = [sys.executable, "-c", CODE, name, kind, method]
    if shutil.which("taskset"):
        cmd = ["taskset", "-c", CPU] + cmd
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=timeout).stdout
    except subprocess.TimeoutExpired:
        return None
    except subprocess.CalledProcessError as exc:
        return {"error": exc.stderr.strip().splitlines()[-1] if exc.stderr else "failed"}
    return json.loads(out.strip().splitlines()[-1])


def measure(name, kind, method, repeats, timeout):
    results = []
    for _ in range(repeats):
        r = run(name, kind, method, timeout)
        if r is None or "error" in r:
            return r
        results.append(r)
    out = dict(results[0])
    out["time"] = statistics.median(r["time"] for r in results)
    out["cpu"] = statistics.median(r["cpu"] for r in results)
    out["times"] = [r["time"] for r in results]
    return out


def cases(chains: range, only: list[str]):
    names = LINEARIZABLE + [f"curved chain {n}" for n in chains]
    for name in names:
        for kind in ("euler", "lifted forward"):
            yield name, kind
    for name in EULER_ONLY:
        yield name, "euler"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--methods", default="pointwise")
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument("--only", nargs="*", default=[])
    ap.add_argument("--chains", default="2-10", help="lengths of the curved chains, e.g. 2-10")
    ap.add_argument("--cpu", default="0", help="the core taskset pins each run to")
    args = ap.parse_args(argv)
    global CPU
    CPU = args.cpu
    lo, hi = (int(k) for k in args.chains.split("-"))
    methods = args.methods.split(",")
    head = f"{'system':<22} {'scheme':<15}"
    for m in methods:
        head += f" {m + ' wall/cpu [s]':>24} {'verdict':>16}"
    if len(methods) > 1:
        head += "  agree"
    print(head)
    print("-" * len(head))
    for name, kind in cases(range(lo, hi + 1), args.only):
        if args.only and not any(o.lower() in name.lower() for o in args.only):
            continue
        line = f"{name:<22} {kind:<15}"
        got = []
        for m in methods:
            r = measure(name, kind, m, args.repeats, args.timeout)
            got.append(r)
            if r is None:
                line += f" {'> ' + format(args.timeout, 'g'):>24} {'—':>16}"
            elif "error" in r:
                line += f" {'error':>24} {r['error'][:16]:>16}"
            else:
                verdict = ("holds" if r["holds"] else "fails") + f" ({r['steps']} st.)"
                line += f" {r['time']:>15.2f} /{r['cpu']:>7.2f} {verdict:>16}"
        if len(methods) > 1:
            ok = [g for g in got if g and "error" not in g]
            if len(ok) == len(got):
                same = all((g["holds"], g["sig"], g["witness"]) == (ok[0]["holds"], ok[0]["sig"], ok[0]["witness"])
                           for g in ok)
                line += "  " + ("yes" if same else "NO")
            else:
                line += "  —"
        print(line, flush=True)


if __name__ == "__main__":
    main()
