"""Cost of the symbolic and pointwise steps on growing systems, one fresh process per case.

    .venv/bin/python benchmarks/bench_symbolic.py [--limit SECONDS] [--quick] [--only SUBSTRING]
        [--core N] [--compare DIR]

Each case runs in a new Python process pinned to one core (``taskset -c 0`` where available;
``--core`` picks another),
so that no cache of an earlier case (sympy's, fldisc's memos) helps it, and under a time limit
(default 120 s of CPU time for the whole process, imports included, enforced by RLIMIT_CPU,
and five times that of wall clock; a case past it is printed as "> limit"). The process imports
fldisc and builds its model before the clock starts; the time printed is the call alone, as the
CPU time of the process (``time.process_time``: on a machine shared with other work, wall time
mostly measures the others), with the wall time beside the answer.

Cases: ``static_fl_test``, ``linearize_by_outputs``, the midpoint scheme's ``certificate``,
``grizzle_test`` on the Euler scheme, and the first ``simulate``, on

- the chains ``fd.examples.curved_chain(n)``, n = 5, 10, 15, 20, 30, 40;
- random polynomial systems (tests/user_models.py), n = 3 … 8: dense ones that are linearizable
  by construction (static test and linearization) and random ones (static test);
- the user models of tests/user_models.py: the Monod chemostat, Spong's Acrobot with eight
  symbolic parameters, the dense 6-state polynomial system.

With ``--compare DIR`` (a directory holding another version of the ``fldisc`` package, e.g.
``git archive main fldisc | tar -x -C DIR``) every case runs twice in a row, first with that
version, and the table shows both times and their ratio: on a shared, noisy machine only ratios
measured side by side mean much.

The table ends with the growth exponent of each family: the slope of log(time) against log(n)
between consecutive finished cases, and over the whole range.
"""

from __future__ import annotations

import argparse
import inspect
import math
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
TESTS = HERE.parent / "tests"

CHAINS = (5, 10, 15, 20, 30, 40)
#: A case may take this many times its CPU limit in wall time (the machine is shared).
WALL_FACTOR = 5
POLYS = (3, 4, 5, 6, 7, 8)


def _cases(quick: bool):
    chains = CHAINS[:3] if quick else CHAINS
    polys = POLYS[:3] if quick else POLYS
    out = []
    for n in chains:
        out += [("chain static", n), ("chain grizzle euler", n)]
    for n in chains[:4]:
        out += [("chain linearize", n), ("chain certificate", n), ("chain simulate", n)]
    for n in polys:
        out += [("dense static", n), ("dense linearize", n), ("random static", n)]
    out += [("monod linearize", 2), ("monod certificate", 2), ("monod static", 2),
            ("acrobot static", 4), ("dense6 static", 6), ("dense6 linearize", 6)]
    return out


# --- what one case runs (in the child process) ------------------------------------------------------

def _scheme(fd, lin, h):
    """The midpoint scheme of the main theorem, whichever signature fl_discretization has."""
    R = fd.midpoint_map()
    if "system" in inspect.signature(fd.fl_discretization).parameters:
        return fd.fl_discretization(lin.system, lin, R, h)
    return fd.fl_discretization(lin, R, h)


def _setup(family: str, n: int):
    """(the call to time, a description of its answer), with the model built untimed."""
    import sympy as sp

    import fldisc as fd

    sys.path.insert(0, str(TESTS))
    import user_models as um

    h = sp.Symbol("h", positive=True)
    if family.startswith("chain"):
        ex = fd.examples.curved_chain(n)
        s = ex.system  # a fresh copy: the example has already linearized its own system
        system = fd.ControlAffineSystem(s.x, s.f, s.g, s.u, name=s.name)
        y = ex.outputs[0]
        if family.endswith("simulate"):
            scheme = ex.scheme("lifted midpoint")
            return lambda: fd.simulate(scheme, ex.x0, ex.controller, h=ex.h, T=ex.T), "trajectory"
        if family.endswith("grizzle euler"):
            return lambda: fd.grizzle_test(fd.euler_discretization(system, h)), "verdict"
    elif family.startswith("dense6"):
        system, y = um.dense_polynomial(6)
    elif family.startswith("dense"):
        system, y = um.dense_polynomial(n)
    elif family.startswith("random"):
        system, y = um.random_polynomial(n, seed=n), None
    elif family.startswith("monod"):
        system, y = um.monod_chemostat()
    elif family.startswith("acrobot"):
        system, y = um.acrobot(), None
    else:  # pragma: no cover - the table names only the families above
        raise ValueError(family)
    if family.endswith("static"):
        return lambda: fd.static_fl_test(system), "verdict"
    if family.endswith("linearize"):
        return lambda: fd.linearize_by_outputs(system, [y]), "linearization"
    if family.endswith("certificate"):
        lin = fd.linearize_by_outputs(system, [y])
        scheme = _scheme(fd, lin, h)
        if family.startswith("monod"):  # numeric checks need the constants, and a regular point
            values = {"mu_m": 1, "K_s": sp.Rational(1, 2), "Y": sp.Rational(1, 2), "S_f": 2}
            return lambda: scheme.verify(at=[0.3, 1.0], params=values), "verdict"
        return lambda: scheme.verify(), "verdict"
    raise ValueError(family)  # pragma: no cover


def _child(family: str, n: int) -> None:
    call, kind = _setup(family, n)
    c0, t0 = time.process_time(), time.perf_counter()
    out = call()
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    answer = ("holds" if out else "fails") if kind == "verdict" else kind
    if kind == "verdict" and family.endswith("static") and out.witness is not None \
            and out.witness.kind == "bracket":
        answer += f" at G_{out.witness.step} {out.witness.pair}"
    print(f"RESULT {cpu:.4f} {dt:.4f} {answer}", flush=True)


# --- the parent: one process per case -----------------------------------------------------------------

def _run(family: str, n: int, limit: float, core: int = 0, package_dir: str | None = None):
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", family, str(n)]
    if shutil.which("taskset"):
        cmd = ["taskset", "-c", str(core)] + cmd
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    if package_dir:
        env["PYTHONPATH"] = os.pathsep.join([package_dir] + [p for p in [env.get("PYTHONPATH")] if p])
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=WALL_FACTOR * limit, env=env,
                              preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_CPU, (math.ceil(limit),) * 2))
    except subprocess.TimeoutExpired:
        return None, f"> {WALL_FACTOR * limit:g} s wall"
    if proc.returncode in (-signal.SIGXCPU, -signal.SIGKILL):
        return None, f"> {limit:g} s"
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            _, cpu, wall, answer = line.split(" ", 3)
            return float(cpu), f"{answer} (wall {float(wall):.2f} s)"
    tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
    return None, f"error: {tail[:70]}"


def _growth(rows) -> list[str]:
    out = []
    families = sorted({f for f, _, _, _ in rows})
    for fam in families:
        pts = [(n, t) for f, n, t, _ in rows if f == fam and t is not None and t > 0]
        if len(pts) < 2:
            continue
        steps = [f"{math.log(t2 / t1) / math.log(n2 / n1):.1f}" for (n1, t1), (n2, t2) in zip(pts, pts[1:])]
        (na, ta), (nb, tb) = pts[0], pts[-1]
        total = math.log(tb / ta) / math.log(nb / na)
        out.append(f"{fam:24s} n^{total:.1f} over n = {na}..{nb} (between consecutive cases: {', '.join(steps)})")
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit", type=float, default=120.0, help="CPU seconds per case (default 120)")
    ap.add_argument("--quick", action="store_true", help="the smaller sizes only")
    ap.add_argument("--only", default="", help="run the cases whose family contains this text")
    ap.add_argument("--core", type=int, default=0, help="the core to pin each case to (default 0)")
    ap.add_argument("--compare", default=None, help="a directory with another fldisc, run first")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        _child(args.child[0], int(args.child[1]))
        return
    other = "" if not args.compare else f" {'other':>9s} {'ratio':>6s}  other's answer"
    print(f"{'case':24s} {'n':>3s} {'cpu s':>9s}  {'answer':34s}{other}")
    rows, before = [], []
    skip, skip_before = set(), set()  # a family past the limit at some n is not run at larger n
    for family, n in _cases(args.quick):
        if args.only not in family or family in skip:
            continue
        extra = ""
        if args.compare:
            tb, ab = (None, "not run") if family in skip_before else \
                _run(family, n, args.limit, args.core, args.compare)
            before.append((family, n, tb, ab))
            if tb is None and family.split()[0] in ("chain", "dense", "random"):
                skip_before.add(family)
        t, answer = _run(family, n, args.limit, args.core)
        rows.append((family, n, t, answer))
        if args.compare:
            ratio = f"{tb / t:6.1f}" if (t and tb) else "      "
            extra = f" {'' if tb is None else f'{tb:9.3f}':>9s} {ratio}  {ab}"
        shown = "" if t is None else f"{t:9.3f}"
        print(f"{family:24s} {n:3d} {shown:>9s}  {answer:34s}{extra}", flush=True)
        if t is None and family.split()[0] in ("chain", "dense", "random"):
            skip.add(family)
    print("\ngrowth with n (slope of log CPU time against log n):")
    for line in _growth(rows):
        print("  " + line)
    if before:
        print("the other version:")
        for line in _growth(before):
            print("  " + line)


if __name__ == "__main__":
    main()
