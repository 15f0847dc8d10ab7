"""Time the formula-building and certifying calls, and compare SymEngine with sympy.

Usage::

    python benchmarks/bench_formulas.py [--repeats 3] [--cpu 0] [--timeout 600] [--only CASE ...]

Each case runs in a fresh subprocess (cold sympy caches), pinned to one core with
``taskset -c CPU`` when available, ``repeats`` times; the table gives the median wall-clock and
CPU time of the call alone (building its inputs is not timed; imports are not timed).

Cases
    Monod chemostat (2 states, 5 symbolic parameters, output X/(S_f − S) − r):
    ``linearize_by_outputs``, ``lin.verify`` (numeric and symbolic), the midpoint
    ``fl_discretization``, its ``certificate`` (numeric and symbolic, with parameter values).
    Targets: linearization ≤ 2 s, both certificates ≤ 5 s.

    Grizzle's pointwise test on ``curved_chain(n)`` Euler, with and without the degree tracking
    of the prime-field values (the price of the printed probability bound).

    SymEngine against sympy (and against the rational-function field fldisc uses) on the work a
    linearization does: Lie derivatives L_f^k y (expanded), a Jacobian, substitution of a
    point. SymEngine is adopted only if it is markedly faster on these (its cases need
    ``pip install symengine``; without it they report the ImportError).
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys

SETUP = r"""
import json, sys, time, random, sympy as sp, fldisc as fd
import fldisc.simulation, scipy.signal  # imports are not timed
X, S = sp.symbols("X S", positive=True)
mu_m, K_s, S_f, Y, r = sp.symbols("mu_m K_s S_f Y r", positive=True)
D = sp.Symbol("D", real=True)
mu = mu_m * S / (K_s + S)
monod = fd.ControlAffineSystem([X, S], [mu * X, -mu * X / Y], [[-X], [S_f - S]], [D],
                               params=[mu_m, K_s, S_f, Y, r], name="Monod")
y = X / (S_f - S) - r
values = {mu_m: 1.0, K_s: 0.5, S_f: 2.0, Y: 0.5, r: 0.3}
case = sys.argv[1]

def timed(fun):
    t, c = time.perf_counter(), time.process_time()
    out = fun()
    return out, time.perf_counter() - t, time.process_time() - c

def lin():
    return fd.linearize_by_outputs(monod, [y])

def chain_output(n):
    ex = fd.examples.curved_chain(n)
    return ex.system, ex.outputs[0]

def lie_sympy(system, out, k):
    chain = [sp.expand(out)]
    for _ in range(k):
        chain.append(fd.lie_derivative(chain[-1], system.f, system.x))
    return chain

def lie_symengine(system, out, k):
    import symengine as se
    x = [se.sympify(s) for s in system.x]
    f = [se.sympify(e) for e in system.f]
    chain = [se.expand(se.sympify(out))]
    for _ in range(k):
        chain.append(se.expand(sum(chain[-1].diff(xi) * fi for xi, fi in zip(x, f))))
    return chain

def lie_field(system, out, k):
    from fldisc.linearization.formulas import rational_field
    K, els = rational_field(list(system.f) + [out], tuple(system.x) + tuple(system.params))
    f, chain = els[:-1], [els[-1]]
    for _ in range(k):
        chain.append(sum((chain[-1].diff(g) * c for g, c in zip(K.gens, f)), K.zero))
    return chain
"""

CASES = {
    "monod linearize_by_outputs": "out, wall, cpu = timed(lin); res = str(out.relative_degrees)",
    "monod verify numeric": "l = lin(); out, wall, cpu = timed(lambda: l.verify(params=values)); res = bool(out)",
    "monod verify symbolic": "l = lin(); out, wall, cpu = timed(lambda: l.verify(method='symbolic')); res = bool(out)",
    "monod fl_discretization midpoint": ("l = lin(); out, wall, cpu = timed(lambda: fd.fl_discretization("
                                         "monod, l, fd.midpoint_map(), 0.1)); res = out.is_explicit"),
    "monod certificate numeric": ("l = lin(); s = fd.fl_discretization(l, fd.midpoint_map(), 0.1); "
                                  "out, wall, cpu = timed(lambda: s.verify(at=[0.3, 1.0], params=values)); "
                                  "res = bool(out)"),
    "monod certificate symbolic": ("l = lin(); s = fd.fl_discretization(l, fd.midpoint_map(), 0.1); "
                                   "out, wall, cpu = timed(lambda: s.verify(at=[0.3, 1.0], params=values, "
                                   "method='symbolic')); res = bool(out)"),
}
for n in (10, 15):
    CASES[f"grizzle curved_chain({n}) euler, degrees tracked"] = (
        f"s = fd.examples.curved_chain({n}).scheme('euler', sp.Symbol('h', positive=True)); "
        "out, wall, cpu = timed(lambda: fd.grizzle_test(s)); res = bool(out)")
    CASES[f"grizzle curved_chain({n}) euler, untracked"] = (
        "from fldisc.pointwise import arith\n"
        "P = arith.PRIME\n"
        "arith.ModPrime.number = lambda self, q: (arith.ModP(q.numerator * arith.inverse_mod(q.denominator)) "
        "if isinstance(q, arith.Fraction) else arith.ModP(int(q)))\n"
        "arith.ModPrime.random = lambda self, rng, positive=False: arith.ModP(rng.randrange(1, P))\n"
        "arith.ModPrime.check = lambda self, v: arith.ModP(v) if isinstance(v, int) else v\n"
        "arith.ModPrime.is_zero = lambda self, v: (v.v if isinstance(v, arith.ModP) else v % P) == 0\n"
        f"s = fd.examples.curved_chain({n}).scheme('euler', sp.Symbol('h', positive=True))\n"
        "out, wall, cpu = timed(lambda: fd.grizzle_test(s)); res = bool(out)")
for label, make, k in (("monod", "monod, y", 3), ("curved_chain(8)", "*chain_output(8)", 7)):
    for how in ("sympy", "symengine", "field"):
        CASES[f"Lie derivatives {label} k={k}: {how}"] = (
            f"out, wall, cpu = timed(lambda: lie_{how}({make}, {k})); res = len(out)")
    CASES[f"Jacobian of the chain {label}: sympy"] = (
        f"ch = lie_sympy({make}, {k}); syst = ({make},)[0]\n"
        "out, wall, cpu = timed(lambda: sp.Matrix(ch).jacobian(sp.Matrix(syst.x))); res = out.shape")
    CASES[f"Jacobian of the chain {label}: symengine"] = (
        "import symengine as se\n"
        f"ch = lie_symengine({make}, {k}); syst = ({make},)[0]\n"
        "out, wall, cpu = timed(lambda: se.Matrix(ch).jacobian(se.Matrix([se.sympify(s) for s in syst.x]))); "
        "res = out.shape")
    CASES[f"substitution of a point {label}: sympy"] = (
        f"ch = lie_sympy({make}, {k}); syst = ({make},)[0]\n"
        "pt = {s: sp.Rational(i + 2, 7) for i, s in enumerate(syst.x + syst.params)}\n"
        "out, wall, cpu = timed(lambda: [e.xreplace(pt) for e in ch]); res = len(out)")
    CASES[f"substitution of a point {label}: symengine"] = (
        "import symengine as se\n"
        f"ch = lie_symengine({make}, {k}); syst = ({make},)[0]\n"
        "pt = {se.sympify(s): se.Rational(i + 2, 7) for i, s in enumerate(syst.x + syst.params)}\n"
        "out, wall, cpu = timed(lambda: [e.xreplace(pt) for e in ch]); res = len(out)")


def run(case: str, cpu: int | None, timeout: float) -> dict:
    code = SETUP + "\n" + CASES[case] + "\nprint(json.dumps({'wall': wall, 'cpu': cpu, 'res': str(res)}))\n"
    cmd = [sys.executable, "-c", code, case]
    if cpu is not None and shutil.which("taskset"):
        cmd = ["taskset", "-c", str(cpu)] + cmd
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"wall": float("inf"), "cpu": float("inf"), "res": f"> {timeout:g} s"}
    if done.returncode != 0:
        return {"wall": float("nan"), "cpu": float("nan"), "res": done.stderr.strip().splitlines()[-1][:60]}
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cpu", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=600)
    ap.add_argument("--only", nargs="*", help="substrings of the case names to run")
    args = ap.parse_args()
    cases = [c for c in CASES if not args.only or any(o in c for o in args.only)]
    print(f"{'case':58s} {'wall (s)':>9s} {'cpu (s)':>9s}  result")
    for case in cases:
        runs = [run(case, args.cpu, args.timeout) for _ in range(args.repeats)]
        wall = statistics.median(r["wall"] for r in runs)
        cpu = statistics.median(r["cpu"] for r in runs)
        print(f"{case:58s} {wall:9.3f} {cpu:9.3f}  {runs[-1]['res']}", flush=True)


if __name__ == "__main__":
    main()
