"""Draw docs/error.png, the README's figure: the paper's run (Example 1, ξ(0) = ((0.5, 0.2, 0.1,
0.2), 0), h = 0.01, T = 10 s, gains 10) on the lifted forward scheme and on plain Euler, and the
global error of each against the continuous closed loop and against the digital loop on the
plant (the book's chapters 6 and 9 compute the same runs).

Run: .venv/bin/python docs/make_figure.py
"""

from pathlib import Path

import numpy as np

import fldisc as fd


def main() -> None:
    ex = fd.examples.paper_example()
    law = ex.controller
    runs = {name: fd.simulate(ex.scheme(kind), ex.x0, law, T=ex.T)
            for name, kind in (("lifted forward (FL)", "lifted forward"), ("plain Euler", "euler"))}
    t = runs["plain Euler"].t
    continuous = fd.reference_trajectory(ex.extended, law, ex.x0, t, loop="continuous")
    digital = fd.reference_trajectory(ex.extended, law, ex.x0, t, loop="digital")
    fig = fd.plots.BookFigure(figsize=(fd.plots.COLUMN_WIDTH, 2.6), layout="constrained")
    left, right = fig.subplots(1, 2, sharey=True)
    for ax, ref, what in ((left, continuous, "against the continuous closed loop"),
                          (right, digital, "against the digital loop on the plant")):
        for j, (name, traj) in enumerate(runs.items()):
            ax.semilogy(t[1:], fd.global_error(traj, ref)[1:], color=f"C{j}", lw=1.3, label=name)
        ax.set_title(what, fontsize=8.5)
        ax.set_xlabel("t [s]", fontsize=8.5)
        ax.tick_params(labelsize=7.5)
        ax.grid(True, alpha=0.3)
    left.set_ylabel(r"$\|\xi(t_k) - \xi_k\|_2$", fontsize=8.5)
    left.legend(fontsize=7.5, loc="lower right")
    out = Path(__file__).with_name("error.png")
    fig.savefig(out, dpi=110)
    for name, traj in runs.items():
        print(f"{name}: max error {np.max(fd.global_error(traj, continuous)):.2e} (continuous loop), "
              f"{np.max(fd.global_error(traj, digital)):.2e} (digital loop)")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
