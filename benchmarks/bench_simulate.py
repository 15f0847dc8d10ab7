"""Speed of the closed-loop simulation (fldisc.simulation) and of the explorer's update.

Run:  python benchmarks/bench_simulate.py            (python-control, CasADi: pip install -e '.[bench]')
      python benchmarks/bench_simulate.py --quick    (fewer repeats, fewer first-call systems)
      python benchmarks/bench_simulate.py --sections 1,2,5   (only those sections)

Prints median wall-clock times, all measured in the same run, after a warm-up that pays for the
compilation (sympy → generated C, built once and cached on disk):

1. one trajectory of the paper's run (lifted forward scheme, ξ(0) = ((0.5, 0.2, 0.1, 0.2), 0),
   h = 1e-2, T = 10 s: 1000 steps, controller included), by every method of fd.simulate, by a
   plain numpy loop written the obvious way, and by python-control's input_output_response on
   the same closed-loop step, each as a ratio to the default path;
2. a batch of 10 000 initial conditions × 1000 steps, keeping the final states only (and, once,
   every state, for the memory);
3. the first call of simulate per system — building the example, the scheme, compiling and
   running — each in a fresh process with an empty cache of compiled code;
4. a widget update (re-simulate, error against the cached continuous reference, redraw, PNG);
5. building the C kernels of a system (Kernel and DigitalKernel) in a fresh process: with an empty
   cache, with the libraries cached but not the generated source, and with both cached.

Nothing here is asserted; the numbers go to README.md ("Speed").
"""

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

import numpy as np
import sympy as sp

import fldisc as fd


def median_time(fn, repeats: int, warmup: int = 1) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def obvious_numpy_loop(ex, scheme, h, K):
    """The loop a reader would write: numpy-lambdified pieces, Newton with numpy.linalg.solve."""
    ext, lin, law = ex.extended, ex.linearization, ex.controller
    x, u = list(ext.x), list(ext.u)
    mu_f = sp.lambdify([x], law.expr, "numpy")
    image_f = sp.lambdify([x, u, scheme.h], scheme.image_form, "numpy")
    rhs_f = sp.lambdify([x, u], ext.rhs, "numpy")
    phi_f = sp.lambdify([x], lin.phi, "numpy")
    jac_f = sp.lambdify([x], lin.jacobian, "numpy")

    def run(x0):
        X = np.empty((K + 1, 5))
        U = np.empty((K, 2))
        X[0] = x0
        for k in range(K):
            xi = X[k]
            mu = np.ravel(mu_f(xi))
            target = np.ravel(image_f(xi, mu, h))
            y = xi + h * np.ravel(rhs_f(xi, mu))          # Euler predictor
            for _ in range(20):                           # Newton on Φ(y) = target
                r = np.ravel(phi_f(y)) - target
                if np.max(np.abs(r)) <= 1e-13 * (1 + np.max(np.abs(target))):
                    break
                y = y - np.linalg.solve(np.asarray(jac_f(y), float), r)
            X[k + 1], U[k] = y, mu
        return X, U

    return run


def python_control_run(ex, scheme, h, K):
    """input_output_response on the same closed-loop step (fldisc's honest step), or (None, why)."""
    try:
        import control
    except ImportError:
        return None, "python-control is not installed (pip install -e '.[bench]')"
    law = ex.controller

    def update(t, xi, u, params):
        return scheme.step(xi, law(xi), h=h)

    sys_ = control.nlsys(update, None, inputs=0, outputs=5, states=5, dt=h, name="lifted forward loop")
    t = np.arange(K + 1) * h

    def run(x0):
        return control.input_output_response(sys_, t, 0.0, initial_state=x0)

    return run, None


def casadi_runs(ex, h, K):
    """The paper's closed-loop step written as a CasADi user would, or (None, why).

    One step in SX: z = Φ(ξ), v = K z, μ = α(ξ) + β(ξ) v, z⁺ = z + h(Az + Bv), ξ⁺ = Φ⁻¹(z⁺) with
    Example 1's explicit inverse (x2 = z2, x1 = z1 + z2², x4 = z4, w the root of
    z5 = w(z3 − w z4 + 1) through w = 0, x3 = z3 − w z4), rolled over K steps by ``mapaccum``.
    Returns {label: (one trajectory, batch of final states)} for CasADi's virtual machine and, when
    a C compiler is there, its ``jit`` at -O3; each callable returns (X, U) or the final states."""
    try:
        import casadi as ca
    except ImportError:
        return None, "CasADi is not installed (pip install -e '.[bench]')"
    K_gain = np.asarray(ex.controller.K, float)
    xi = ca.SX.sym("xi", 5)
    x1, x2, x3, x4, w = (xi[i] for i in range(5))
    z = ca.vertcat(x1 - x2**2, x2, w * x4 + x3, x4, w * x3 + w)
    v = ca.mtimes(ca.DM(K_gain), z)
    den = -w * x4 + x3 + 1
    mu = ca.vertcat((-w**2 * (x3 + 1) ** 2 + (x3 + 1) * v[0] - x4 * v[1]) / den,
                    (w**3 * (x3 + 1) - w * v[0] + v[1]) / den)
    A = np.diag(np.ones(4), 1)
    A[2, 3] = 0.0
    B = np.zeros((5, 2))
    B[2, 0] = B[4, 1] = 1.0
    zn = z + h * (ca.mtimes(ca.DM(A), z) + ca.mtimes(ca.DM(B), v))
    s3 = zn[2] + 1
    wn = 2 * zn[4] / (s3 + ca.sqrt(s3**2 - 4 * zn[3] * zn[4]))
    xin = ca.vertcat(zn[0] + zn[1] ** 2, zn[1], zn[2] - wn * zn[3], zn[3], wn)
    runs = {}
    variants = [("CasADi, virtual machine", {})]
    if shutil.which(os.environ.get("CC", "cc").split()[0]):
        variants.append(("CasADi, jit -O3", {"jit": True, "compiler": "shell",
                                             "jit_options": {"flags": ["-O3"]}}))
    for label, opts in variants:
        step = ca.Function("step", [xi], [xin, mu], opts)
        roll = step.mapaccum("roll", K)
        final = ca.Function("final", [xi], [roll(xi)[0][:, -1]], opts)
        batch = final.map(10_000, "thread", 2)

        def one(x0, roll=roll):
            Xs, Us = roll(x0)
            return np.hstack([np.asarray(x0, float)[:, None], np.asarray(Xs)]).T, np.asarray(Us).T

        def many(X0, batch=batch):
            return np.asarray(batch(X0.T)).T

        runs[label] = (one, many)
    return runs, None


FIRST_CALL = """
import json, sys, time
t0 = time.perf_counter()
import fldisc as fd
t1 = time.perf_counter()
name, arg = sys.argv[1], sys.argv[2]
ex = fd.examples.curved_chain(int(arg)) if name == "curved chain" else fd.examples.GALLERY[name]()
scheme = ex.scheme("lifted forward")
t2 = time.perf_counter()
traj = fd.simulate(scheme, ex.x0, ex.controller, T=ex.T, params=ex.params or None)
t3 = time.perf_counter()
print(json.dumps(dict(example=t2 - t1, simulate=t3 - t2, total=t3 - t1, method=traj.method, n=ex.extended.n)))
"""


def first_call(name: str, arg: str = "") -> dict:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "FLDISC_CACHE": cache}
        out = subprocess.run([sys.executable, "-c", FIRST_CALL, name, arg], capture_output=True, text=True,
                             env=env, check=True)
    return json.loads(out.stdout)


BUILD = """
import sys, time
import fldisc as fd
from fldisc.simulation.digital import DigitalKernel
from fldisc.simulation.kernel import Kernel
ex = getattr(fd.examples, sys.argv[1])()
scheme, lin = ex.scheme("lifted forward"), ex.linearization
lin.singular_set, lin.feedback, lin.jacobian      # the symbolic work simulate does anyway
t0 = time.perf_counter()
Kernel(scheme, lin)
t1 = time.perf_counter()
DigitalKernel(lin)
print(t1 - t0, time.perf_counter() - t1)
"""


def build_times(name: str) -> dict:
    """Seconds to build the two kernels of an example in fresh processes: cold (empty cache),
    "libraries only" (the generated .c sources removed) and warm (both cached)."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "FLDISC_CACHE": cache}

        def run():
            res = subprocess.run([sys.executable, "-c", BUILD, name], capture_output=True, text=True, env=env,
                                 check=True)
            return tuple(map(float, res.stdout.split()))
        out["cold"] = run()
        for c_file in os.listdir(cache):
            if c_file.endswith(".c"):
                os.remove(os.path.join(cache, c_file))
        out["libraries only"] = run()
        out["warm"] = run()
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--sections", default="1,2,3,4,5", help="the sections to run, e.g. 1,2")
    args = ap.parse_args()
    sections = {int(x) for x in args.sections.split(",")}
    rep = 5 if args.quick else 21
    rep_slow = 2 if args.quick else 5
    rep_batch = 1 if args.quick else 3

    ex = fd.examples.paper_example()
    lifted = ex.scheme("lifted forward")
    h, T, K = ex.h, ex.T, round(ex.T / ex.h)
    law = ex.controller

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.processor() or platform.platform()}; "
          f"Python {platform.python_version()}, numpy {np.__version__}, sympy {sp.__version__}")
    print(f"load average at start: {os.getloadavg()[0]:.2f}")

    if 1 in sections or 2 in sections:
        single_and_batch(ex, lifted, h, T, K, law, rep, rep_slow, rep_batch, sections)
    if 3 in sections:
        first_calls(args.quick)
    if 4 in sections:
        widget_updates(ex)
    if 5 in sections:
        print("\n5. Building the kernels (fresh process; Kernel of the lifted forward scheme, DigitalKernel)")
        for name in ("paper_example", "pvtol"):
            for state, (t_loop, t_digital) in build_times(name).items():
                print(f"   {name:14s} {state:15s} Kernel {t_loop:6.3f} s   DigitalKernel {t_digital:6.3f} s")
    print(f"\nload average at end: {os.getloadavg()[0]:.2f}")


def single_and_batch(ex, lifted, h, T, K, law, rep, rep_slow, rep_batch, sections):
    ref_traj = fd.simulate(lifted, ex.x0, law, T=T)
    rows = []
    t_def = median_time(lambda: fd.simulate(lifted, ex.x0, law, T=T), rep)
    rows.append(("fd.simulate, default (compiled: generated C)", t_def, ""))
    t_lin = median_time(lambda: fd.simulate(lifted, ex.x0, law, T=T, method="linear"), rep)
    rows.append(("fd.simulate, linear (z-recursion, generated C)", t_lin, ""))
    t_step = median_time(lambda: fd.simulate(lifted, ex.x0, law, T=T, method="step"), rep_slow)
    rows.append(("fd.simulate, step (the honest loop, numpy Newton)", t_step, ""))
    obvious = obvious_numpy_loop(ex, lifted, h, K)
    X, _ = obvious(ex.x0)
    t_obv = median_time(lambda: obvious(ex.x0), rep_slow)
    rows.append(("plain numpy loop, the obvious way", t_obv, f"max |Δξ| vs fldisc {np.max(np.abs(X - ref_traj.x)):.1e}"))
    pc, why = python_control_run(ex, lifted, h, K)
    if pc is not None:
        resp = pc(ex.x0)
        check = np.max(np.abs(np.asarray(resp.states).T - ref_traj.x))
        t_pc = median_time(lambda: pc(ex.x0), rep_slow)
        rows.append(("python-control input_output_response, same step", t_pc, f"max |Δξ| vs fldisc {check:.1e}"))
    else:
        rows.append(("python-control input_output_response", float("nan"), why))
    peers, why = casadi_runs(ex, h, K)
    for label, (one, _) in (peers or {}).items():
        X, U = one(ex.x0)
        check = max(np.max(np.abs(X - ref_traj.x)), np.max(np.abs(U - ref_traj.u)))
        rows.append((f"{label}, mapaccum", median_time(lambda: one(ex.x0), rep),
                     f"max |Δξ|, |Δμ| vs fldisc {check:.1e}"))
    if peers is None:
        rows.append(("CasADi", float("nan"), why))
    print(f"\n1. One trajectory of the paper's run: lifted forward scheme, {K} steps, controller included")
    print(f"   {'implementation':52s} {'median':>10s} {'ratio':>8s}   note")
    for name, t, note in rows:
        print(f"   {name:52s} {t * 1e3:8.2f} ms {t / t_def:7.1f}x   {note}")
    print(f"   target: ≤ 1.0 ms on the default path: {'met' if t_def <= 1e-3 else 'NOT met'} ({t_def * 1e3:.2f} ms)")
    jit = [t for name, t, _ in rows if name.startswith("CasADi, jit")]
    if jit:
        print(f"   fd.simulate / CasADi jit: {t_def / jit[0]:.2f} (goal ≤ 1)")

    rng = np.random.default_rng(0)
    X0 = ex.x0 + 0.05 * rng.standard_normal((10_000, 5))
    print(f"\n2. A batch of {len(X0)} initial conditions × {K} steps")
    t_batch = {}
    for method in ("linear", "compiled"):
        t_batch[method] = median_time(lambda: fd.simulate(lifted, X0, law, T=T, method=method, keep="final"),
                                      rep_batch)
        print(f"   fd.simulate, {method:9s} keep='final'  {t_batch[method]:6.2f} s"
              f"{'  (default for a batch)' if method == 'linear' else ''}")
    t0 = time.perf_counter()
    full = fd.simulate(lifted, X0, law, T=T)
    t_full = time.perf_counter() - t0
    print(f"   fd.simulate, linear    keep='all'    {t_full:6.2f} s  (x: {full.x.nbytes / 1e6:.0f} MB; "
          f"keep='final': {full.x[:, [0, -1]].nbytes / 1e6:.1f} MB)")
    print(f"   target: ≤ 0.5 s: {'met' if t_batch['linear'] <= 0.5 else 'NOT met'} ({t_batch['linear']:.2f} s)")
    finals = fd.simulate(lifted, X0, law, T=T, keep="final").x[:, -1]
    for label, (_, many) in (peers or {}).items():
        t_peer = median_time(lambda: many(X0), rep_batch)
        check = np.max(np.abs(many(X0) - finals))
        print(f"   {label + ', map(thread, 2)':34s} {t_peer:6.2f} s  (max |Δξ_K| vs fldisc {check:.1e}); "
              f"fd.simulate / this: {t_batch['linear'] / t_peer:.2f}" + (" (goal ≤ 0.5)" if "jit" in label else ""))
    del full


def first_calls(quick):
    print("\n3. First call of simulate per system (fresh process, empty cache of compiled code; lifted forward "
          "scheme, default T)")
    print(f"   {'system':24s} {'n':>3s} {'example':>9s} {'simulate':>9s} {'total':>8s}")
    systems = [(n, "") for n, make in fd.examples.GALLERY.items() if make().is_linearizable and n != "curved chain"]
    systems += [("curved chain", str(n)) for n in ((4, 10) if quick else range(2, 11))]
    worst = 0.0
    for name, arg in systems:
        r = first_call(name, arg)
        worst = max(worst, r["total"])
        label = f"{name} {arg}".strip()
        print(f"   {label:24s} {r['n']:3d} {r['example']:8.2f}s {r['simulate']:8.2f}s {r['total']:7.2f}s")
    print(f"   target: ≤ 2 s for every system: {'met' if worst <= 2 else 'NOT met'} (worst {worst:.2f} s)")


def widget_updates(ex):
    E = fd.widgets.explorer(ex)
    E.render(E.update())
    for s in fd.widgets.SCHEMES:
        E.update(scheme=s)
    moves = [("h", dict(h=float(hv))) for hv in np.geomspace(0.003, 0.1, 8)]
    moves += [("x0 (new reference)", dict(x1=0.5 + float(dx))) for dx in np.linspace(-0.2, 0.2, 6)]
    moves += [("gains (new reference)", dict(k1=kk)) for kk in (5.0, 8.0, 12.0, 15.0)]
    moves += [("scheme", dict(scheme=s)) for s in fd.widgets.SCHEMES]
    times, by_kind = [], {}
    for kind, values in moves:
        t0 = time.perf_counter()
        E.render(E.update(**values))
        dt = time.perf_counter() - t0
        times.append(dt)
        by_kind.setdefault(kind, []).append(dt)
    med = statistics.median(times)
    print(f"\n4. A widget update (simulate, error, redraw, PNG), {len(moves)} slider moves: median {med * 1e3:.0f} ms")
    for kind, ts in by_kind.items():
        print(f"   {kind:24s} median {statistics.median(ts) * 1e3:6.0f} ms  over {len(ts)}")


if __name__ == "__main__":
    main()
