"""Time every chapter of the book and its slowest cells, as nbmake executes them.

Usage::

    python benchmarks/bench_notebooks.py [--top 5] [--timeout 600] [--json FILE] [NOTEBOOK ...]

Each notebook (default: every ``book/*.ipynb``) runs in a fresh kernel of this Python with its
own folder as the working directory, as nbmake and Jupyter Book run it, through nbclient; the
notebook files are read, never written. The table gives, per chapter, the wall-clock time of
the kernel's start and of the whole execution, the sum of the cells' own times (from the
kernel's ``execute_input`` to its ``execute_reply``), the CPU time of the kernel and of the
processes it waited for (compilers), and the ``--top`` slowest cells with their index and first
line. The chapters are listed longest first: the order in which the Makefile
gives them to nbmake's two workers (``NOTEBOOKS``), so that the longest start first.

The machine is shared: compare chapters measured in one run, not numbers of different runs.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from datetime import datetime
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]

#: Run in the kernel after the last cell: the CPU seconds of the kernel and of the processes it
#: waited for (compilers), which a loaded machine changes much less than the wall-clock time.
CPU_PROBE = "import os as _os; _t = _os.times(); print(_t[0] + _t[1] + _t[2] + _t[3])"


def cell_seconds(cell) -> float:
    """The kernel-side run time of an executed code cell (0.0 when it has no timing)."""
    timing = cell.get("metadata", {}).get("execution", {})
    start, end = timing.get("iopub.execute_input"), timing.get("shell.execute_reply")
    if not (start and end):
        return 0.0
    return (datetime.fromisoformat(end) - datetime.fromisoformat(start)).total_seconds()


def time_notebook(path: Path, timeout: float) -> dict:
    """Execute ``path`` in a fresh kernel and return its timings (seconds)."""
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=timeout, kernel_name="python3", record_timing=True,
                            resources={"metadata": {"path": str(path.parent)}})
    t0 = time.perf_counter()
    with client.setup_kernel():
        t1 = time.perf_counter()
        for index, cell in enumerate(nb.cells):
            client.execute_cell(cell, index)
        nb.cells.append(nbformat.v4.new_code_cell(CPU_PROBE))
        client.execute_cell(nb.cells[-1], len(nb.cells) - 1)
        probe = nb.cells.pop()
    t2 = time.perf_counter()
    cpu = float(probe.outputs[0]["text"])
    cells = [(cell_seconds(c), i, (c.source.splitlines() or [""])[0])
             for i, c in enumerate(nb.cells) if c.cell_type == "code"]
    return {"notebook": path.name, "kernel_start": t1 - t0, "wall": t2 - t0, "cpu": cpu,
            "cells": sum(s for s, _, _ in cells), "slowest": sorted(cells, reverse=True)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("notebooks", nargs="*", type=Path)
    parser.add_argument("--top", type=int, default=5)
    parser.add_argument("--timeout", type=float, default=600)
    parser.add_argument("--json", type=Path, help="also write the timings to this file")
    args = parser.parse_args(argv)
    paths = args.notebooks or sorted((ROOT / "book").glob("*.ipynb"))
    results = []
    for path in paths:
        results.append(time_notebook(path.resolve(), args.timeout))
        r = results[-1]
        print(f"{r['notebook']:<36} {r['wall']:7.1f} s", file=sys.stderr, flush=True)
    results.sort(key=lambda r: r["wall"], reverse=True)
    print(f"{'chapter':<36} {'kernel':>7} {'cells':>7} {'wall':>7} {'cpu':>7}")
    for r in results:
        print(f"{r['notebook']:<36} {r['kernel_start']:7.1f} {r['cells']:7.1f} {r['wall']:7.1f} "
              f"{r['cpu']:7.1f}")
        for seconds, index, first in r["slowest"][:args.top]:
            print(f"    cell {index:3d} {seconds:7.2f} s  {first[:60]}")
    total = sum(r["wall"] for r in results)
    cpu = sum(r["cpu"] for r in results)
    print(f"{'total':<36} {'':>7} {'':>7} {total:7.1f} {cpu:7.1f}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
