"""Speed of the closed-loop simulation (fldisc.simulate) and of the explorer's update.

Run:  python benchmarks/bench_simulate.py            (python-control: pip install -e '.[bench]')
      python benchmarks/bench_simulate.py --quick    (fewer repeats)

Prints one table of median wall-clock times, all measured in the same run, after a warm-up that
pays for compilation (sympy → generated Python) and for the first touch of fresh memory:

1. one trajectory of the paper's run (lifted forward scheme, ξ(0) = ((0.5, 0.2, 0.1, 0.2), 0),
   h = 1e-2, T = 10 s: 1000 steps, controller included), by
   - fd.simulate, method "compiled" (the default for one trajectory: the generated loop);
   - fd.simulate, method "linear" (z_{k+1} = (A_h + B_hK)z_k, then Φ⁻¹ vectorized);
   - fd.simulate, method "step" (the honest loop: the scheme's own Newton solver per step);
   - a plain numpy loop written the obvious way (lambdified numpy functions of the law, of the
     image Φ(ξ_k) + h DΦ(ξ_k)(F + Gμ_k), of Φ and DΦ, and Newton with numpy.linalg.solve);
   - python-control's input_output_response on a discrete-time NonlinearIOSystem whose update
     function is the same closed-loop step (fldisc's fused step on floats);
   with each ratio to the "compiled" time;
2. a batch of 10 000 initial conditions × 1000 steps (methods "linear", the default for a batch,
   and "compiled");
3. a widget update (re-simulate, error against the cached continuous reference, redraw the
   three panels and encode the PNG), over a sequence of slider moves.

Nothing here is asserted; the numbers go to README.md ("Speed").
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
import sympy as sp

import fldisc as fd
from fldisc.simulate import _compiled_loop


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
    x, u, hs = list(ext.x), list(ext.u), fd.schemes.H
    mu_f = sp.lambdify([x], law.expr, "numpy")
    image_f = sp.lambdify([x, u, hs], scheme.image_form, "numpy")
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
    """input_output_response on the same closed-loop step, or (None, reason)."""
    try:
        import control
    except ImportError:
        return None, "python-control is not installed (pip install -e '.[bench]')"
    loop = _compiled_loop(scheme, ex.linearization, 0)
    step = loop.step_scalar
    kv = tuple(float(k) for k in np.asarray(ex.controller.K.tolist(), float).ravel())
    n = 5

    def update(t, xi, u, params):
        return np.array(step(tuple(xi.tolist()), (h,), kv, ())[:n])

    sys_ = control.nlsys(update, None, inputs=0, outputs=n, states=n, dt=h, name="lifted forward loop")
    t = np.arange(K + 1) * h

    def run(x0):
        return control.input_output_response(sys_, t, 0.0, initial_state=x0)

    return run, None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    args = ap.parse_args()
    rep = 5 if args.quick else 21
    rep_slow = 2 if args.quick else 5
    rep_batch = 1 if args.quick else 3

    ex = fd.examples.paper_example()
    H = fd.schemes.H
    lifted = fd.fl_discretization(ex.extended, ex.linearization, fd.forward_euler_map(), H)
    h, T, K = ex.h, ex.T, round(ex.T / ex.h)
    law = ex.controller

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.processor() or platform.platform()}; "
          f"Python {platform.python_version()}, numpy {np.__version__}, sympy {sp.__version__}")
    print(f"load average at start: {os.getloadavg()[0]:.2f}")

    t0 = time.perf_counter()
    ref_traj = fd.simulate(lifted, ex.x0, law, h, T)
    print(f"first call (compiles the loop): {time.perf_counter() - t0:.2f} s")

    rows = []
    t_comp = median_time(lambda: fd.simulate(lifted, ex.x0, law, h, T, method="compiled"), rep)
    rows.append(("fd.simulate, compiled (default)", t_comp, ""))
    t_lin = median_time(lambda: fd.simulate(lifted, ex.x0, law, h, T, method="linear"), rep)
    rows.append(("fd.simulate, linear (z-recursion)", t_lin, ""))
    t_step = median_time(lambda: fd.simulate(lifted, ex.x0, law, h, T, method="step"), rep_slow)
    rows.append(("fd.simulate, step (scheme's Newton per step)", t_step, ""))

    obvious = obvious_numpy_loop(ex, lifted, h, K)
    X, _ = obvious(ex.x0)
    check = np.max(np.abs(X - ref_traj.x))
    t_obv = median_time(lambda: obvious(ex.x0), rep_slow)
    rows.append(("plain numpy loop, the obvious way", t_obv, f"max |Δξ| vs fldisc {check:.1e}"))

    pc, why = python_control_run(ex, lifted, h, K)
    if pc is not None:
        resp = pc(ex.x0)
        check = np.max(np.abs(np.asarray(resp.states).T - ref_traj.x))
        t_pc = median_time(lambda: pc(ex.x0), rep_slow)
        rows.append(("python-control input_output_response, same step", t_pc, f"max |Δξ| vs fldisc {check:.1e}"))
    else:
        rows.append(("python-control input_output_response", float("nan"), why))

    print(f"\n1. One trajectory of the paper's run: lifted forward scheme, {K} steps, controller included")
    print(f"   {'implementation':52s} {'median':>10s} {'ratio':>8s}   note")
    for name, t, note in rows:
        ratio = t / t_comp if t == t else float("nan")
        print(f"   {name:52s} {t * 1e3:8.2f} ms {ratio:7.1f}x   {note}")
    print(f"   target: ≤ 5 ms for the default path: {'met' if t_comp <= 5e-3 else 'NOT met'} "
          f"({t_comp * 1e3:.2f} ms)")

    rng = np.random.default_rng(0)
    X0 = ex.x0 + 0.05 * rng.standard_normal((10_000, 5))
    print(f"\n2. A batch of {len(X0)} initial conditions × {K} steps (x: {len(X0)}×{K + 1}×5 floats)")
    for method in ("linear", "compiled"):
        tb = median_time(lambda: fd.simulate(lifted, X0, law, h, T, method=method), rep_batch)
        note = "(default for a batch)" if method == "linear" else ""
        print(f"   fd.simulate, {method:9s} {tb:8.2f} s  {note}")
        if method == "linear":
            t_batch = tb
    print(f"   target: ≤ 2 s: {'met' if t_batch <= 2 else 'NOT met'} ({t_batch:.2f} s)")

    E = fd.widgets.explorer(ex)
    E.render(E.update())  # warm-up: compile the three schemes' loops, build the figure
    for s in fd.widgets.SCHEMES:
        E.update(scheme=s)
    moves = []
    for hv in np.geomspace(0.003, 0.1, 8):
        moves.append(("h", dict(h=float(hv))))
    for dx in np.linspace(-0.2, 0.2, 6):
        moves.append(("x0 (new reference)", dict(x1=0.5 + float(dx))))
    for kk in (5.0, 8.0, 12.0, 15.0):
        moves.append(("gains (new reference)", dict(k1=kk)))
    for s in fd.widgets.SCHEMES:
        moves.append(("scheme", dict(scheme=s)))
    times, by_kind = [], {}
    for kind, values in moves:
        t0 = time.perf_counter()
        E.render(E.update(**values))
        dt = time.perf_counter() - t0
        times.append(dt)
        by_kind.setdefault(kind, []).append(dt)
    sim_only = median_time(lambda: E.compute(h=0.01), rep)
    med = statistics.median(times)
    print(f"\n3. A widget update (simulate, error, redraw, PNG), {len(moves)} slider moves")
    print(f"   median over all moves: {med * 1e3:.0f} ms   (of which simulate + error at h = 0.01: "
          f"{sim_only * 1e3:.0f} ms)")
    for kind, ts in by_kind.items():
        print(f"   {kind:24s} median {statistics.median(ts) * 1e3:6.0f} ms  over {len(ts)}")
    print(f"   target: ≤ 150 ms median: {'met' if med <= 0.150 else 'NOT met'} ({med * 1e3:.0f} ms)")
    print(f"\nload average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
