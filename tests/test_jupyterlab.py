"""Chapter 6 as a Jupyter reader sees it: a real JupyterLab, driven by headless Chromium.

A JupyterLab server (the ``lab`` extra: JupyterLab 4.5 with jupyterlab-myst) is started on
127.0.0.1, on a free port, with a token, no browser and the project's kernel (this interpreter),
on a copy of ``book/`` in a temporary folder, so that nothing it saves reaches the sources.
Debian's Chromium, driven by Playwright as in tests/test_browser.py, opens
``06_simulation.ipynb`` there, with every request to another host aborted, and the test checks:

- the MyST roles of the chapter's text ({cite}, {doc}, {numref}) are rendered, not shown raw;
- Run All executes every code cell without an error, in the project's interpreter;
- the ipywidgets explorer shows a figure; typing a step into the h control's readout, then
  pressing the "lifted midpoint" scheme button, each replaces the figure, and afterwards the
  figure shown is exactly the PNG of the kernel's current run, whose step and scheme are the
  ones the controls show, and whose error agrees with a run computed here, independently of
  the widget.

It waits only on deterministic signals (the kernel's execution state, every code cell's
execution count, the digest of the displayed image), with generous timeouts for a busy 2-core
machine. Without JupyterLab, Playwright or Chromium it is skipped with a message; in CI (``CI``
set) that is a failure.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

import fldisc as fd

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = "06_simulation.ipynb"

#: Bounds on each wait, never reached by a passing run: the server's start (s), running every
#: cell of the chapter (ms: well under a minute on an idle machine, minutes beside another
#: `make test` and other work on two cores) and one update of the explorer (ms).
STARTUP_S = 300
RUN_ALL_MS = 900_000
UPDATE_MS = 300_000

#: The h the test types into the explorer's readout, and the scheme button it presses.
NEW_H = 0.05
NEW_SCHEME = "lifted midpoint"

#: What an unrendered MyST role leaves in the text of a markdown cell (CommonMark turns its
#: backticks into a code span, so the role's name in braces is what shows).
RAW_ROLE = re.compile(r"\{(?:cite|doc|numref|eq|ref|prf:ref)(?::\w+)?\}")

#: Python run in the kernel after the interaction: what the explorer last computed and shows.
KERNEL_REPORT = """
import hashlib as _h, json as _j, sys as _s
_E = [o for o in Out.values() if type(o).__name__ == "Explorer"][-1]
_v = _E.current
print(_j.dumps({"executable": _s.executable, "example": _E.example.name,
                "h": _v.h, "asked": _E.values()["h"], "scheme": _v.values["scheme"],
                "ok": _v.ok, "max_error": _v.info.get("max_error"),
                "png": _h.sha256(_E.render(_v)[0] or b"").hexdigest()}))
"""

#: SHA-256 of the image the explorer displays (null while it has none), computed in the page.
IMAGE_DIGEST_JS = """async () => {
  const img = document.querySelector('.jp-Notebook .widget-vbox .widget-image');
  if (!img || !img.src) return null;
  const data = await (await fetch(img.src)).arrayBuffer();
  const hash = await crypto.subtle.digest('SHA-256', data);
  return Array.from(new Uint8Array(hash)).map(b => b.toString(16).padStart(2, '0')).join('');
}"""

#: The state of the open notebook, from JupyterLab's own models (window.jupyterapp).
NOTEBOOK_STATE_JS = """() => {
  const panel = window.jupyterapp && window.jupyterapp.shell.currentWidget;
  if (!panel || !panel.content || !panel.content.model || !panel.sessionContext) return null;
  const kernel = panel.sessionContext.session && panel.sessionContext.session.kernel;
  const cells = [];
  const model = panel.content.model;
  for (let i = 0; i < model.cells.length; i++) {
    const cell = model.cells.get(i);
    if (cell.type !== 'code') continue;
    const errors = [];
    for (let j = 0; j < cell.outputs.length; j++) {
      const out = cell.outputs.get(j).toJSON();
      if (out.output_type === 'error') errors.push(out.ename + ': ' + out.evalue);
    }
    cells.push({index: i, count: cell.executionCount, errors: errors});
  }
  return {kernel: kernel ? kernel.status : null, cells: cells};
}"""

#: Runs code in the notebook's kernel without touching the notebook; resolves to its stdout.
KERNEL_EXEC_JS = """async (code) => {
  const panel = window.jupyterapp.shell.currentWidget;
  const future = panel.sessionContext.session.kernel.requestExecute(
    {code: code, silent: false, store_history: false});
  let text = '';
  future.onIOPub = (msg) => {
    if (msg.header.msg_type === 'stream') text += msg.content.text;
    if (msg.header.msg_type === 'error') text += 'ERROR ' + msg.content.ename + ': ' + msg.content.evalue;
  };
  await future.done;
  return text;
}"""


def _unavailable(reason: str):
    """Skip where JupyterLab or the browser is missing; in CI (``CI`` set) that is a failure."""
    if os.environ.get("CI"):
        pytest.fail(f"JupyterLab test cannot run in CI: {reason}")
    pytest.skip(reason)


def _chromium() -> str | None:
    for candidate in (os.environ.get("FLDISC_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium"),
                      shutil.which("chromium-browser")):
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return candidate
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _get(url: str) -> int:
    try:
        with urllib.request.urlopen(url, timeout=10) as response:
            return response.status
    except (urllib.error.URLError, OSError):
        return 0


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """A JupyterLab server on a copy of book/; yields (base URL, token)."""
    try:
        import jupyterlab  # noqa: F401
        import jupyterlab_myst  # noqa: F401
    except ImportError as exc:
        _unavailable(f"JupyterLab or jupyterlab-myst is not installed ({exc}; the lab extra, in dev, "
                     "installs both: `make venv`)")
    tmp = tmp_path_factory.mktemp("lab")
    root = tmp / "book"
    shutil.copytree(ROOT / "book", root, ignore=shutil.ignore_patterns(".*", "_build"))
    env = {**os.environ,
           # a clean Jupyter: no user settings, workspaces, kernelspecs or running-server files
           "JUPYTER_CONFIG_DIR": str(tmp / "config"), "JUPYTER_DATA_DIR": str(tmp / "data"),
           "JUPYTER_RUNTIME_DIR": str(tmp / "runtime"),
           "JUPYTERLAB_SETTINGS_DIR": str(tmp / "settings"),
           "JUPYTERLAB_WORKSPACES_DIR": str(tmp / "workspaces"),
           "JUPYTER_PLATFORM_DIRS": "1"}
    # every cell in the page (JupyterLab 4 otherwise renders only the cells near the viewport)
    tracker = tmp / "settings" / "@jupyterlab" / "notebook-extension" / "tracker.jupyterlab-settings"
    tracker.parent.mkdir(parents=True)
    tracker.write_text(json.dumps({"windowingMode": "none"}), encoding="utf-8")
    port, token = _free_port(), secrets.token_hex(16)
    cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
           "--ServerApp.port_retries=0", f"--IdentityProvider.token={token}",
           f"--ServerApp.root_dir={root}", "--LabApp.expose_app_in_browser=True",
           "--LabApp.news_url=", "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
           "--LabApp.extension_manager=readonly"]
    if os.geteuid() == 0:  # containers and CI runners often run as root
        cmd.append("--allow-root")
    log = (tmp / "server.log").open("w")
    server = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, cwd=tmp)
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + STARTUP_S
    while _get(f"{base}/api/status?token={token}") != 200:
        if server.poll() is not None or time.monotonic() > deadline:
            server.kill()
            log.close()
            pytest.fail(f"JupyterLab did not start ({' '.join(cmd)}):\n{(tmp / 'server.log').read_text()[-3000:]}")
        time.sleep(0.5)
    yield base, token
    server.terminate()
    try:
        server.wait(timeout=30)
    except subprocess.TimeoutExpired:
        server.kill()
        server.wait()
    log.close()


@pytest.fixture(scope="module")
def page(lab):
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("Playwright is not installed (the test extra installs it, pinned in constraints.txt)")
    chromium = _chromium()
    if chromium is None:
        _unavailable("Chromium not found at /usr/bin/chromium (install Debian's `chromium`, or set "
                     "FLDISC_CHROMIUM)")
    base, token = lab
    manager = sync_playwright().start()
    try:
        browser = manager.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--disable-gpu"])
    except Exception as exc:  # a broken install is a failure, not a skip
        manager.stop()
        pytest.fail(f"cannot launch {chromium}: {exc}")
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    context.set_default_timeout(UPDATE_MS)
    context.route("**/*", lambda r: r.continue_() if r.request.url.startswith(base + "/") else r.abort())
    pg = context.new_page()
    pg.page_errors = []
    pg.on("pageerror", lambda exc: pg.page_errors.append(str(exc)))
    pg.goto(f"{base}/lab/tree/{NOTEBOOK}?token={token}", timeout=RUN_ALL_MS)
    pg.wait_for_function("() => { const s = (" + NOTEBOOK_STATE_JS + ")(); return s && s.kernel === 'idle'; }",
                         timeout=RUN_ALL_MS)
    yield pg
    browser.close()
    manager.stop()


def _state(pg) -> dict:
    return pg.evaluate(NOTEBOOK_STATE_JS)


def _wait_idle(pg, timeout=UPDATE_MS):
    pg.wait_for_function("() => (" + NOTEBOOK_STATE_JS + ")().kernel === 'idle'", timeout=timeout)


def _wait_new_image(pg, old: str | None) -> str:
    """Wait until the explorer shows an image other than ``old`` and has settled: the kernel
    idle and the same image over three polls half a second apart (one control move may cause
    more than one update); return the image's digest."""
    deadline = time.monotonic() + UPDATE_MS / 1000
    seen: list[tuple[str | None, str | None]] = []
    steady = 0
    while time.monotonic() < deadline:
        digest, kernel = pg.evaluate(IMAGE_DIGEST_JS), _state(pg)["kernel"]
        settled = digest is not None and digest != old and kernel == "idle"
        steady = steady + 1 if settled and seen and seen[-1] == (digest, kernel) else int(settled)
        if steady >= 3:
            return digest
        if not seen or seen[-1] != (digest, kernel):
            seen.append((digest, kernel))
        pg.wait_for_timeout(500)
    pytest.fail(f"the explorer's image did not settle on a new one in {UPDATE_MS / 1000:.0f} s; "
                f"(image digest, kernel) seen: {[(d and d[:8], k) for d, k in seen]}")


def test_myst_roles_render(page):
    # jupyterlab-myst renders a markdown cell into .myst, JupyterLab's own renderer into
    # .jp-RenderedMarkdown (where the roles stay raw)
    rendered = ".jp-MarkdownCell .myst, .jp-MarkdownCell .jp-RenderedMarkdown"
    cells = json.loads((ROOT / "book" / NOTEBOOK).read_text(encoding="utf-8"))["cells"]
    count = sum(c["cell_type"] == "markdown" for c in cells)
    page.wait_for_function(f"() => document.querySelectorAll({json.dumps(rendered)}).length >= {count}",
                           polling=250)
    texts = page.eval_on_selector_all(rendered, "els => els.map(e => e.innerText)")
    assert page.locator(".jp-MarkdownCell .myst a").count() > 0, "no link rendered from a MyST role"
    raw = [t[max(0, m.start() - 30):m.end() + 30] for t in texts for m in RAW_ROLE.finditer(t)]
    assert not raw, f"MyST roles shown as raw text in JupyterLab (is jupyterlab-myst enabled?): {raw[:5]}"


def test_run_all_then_explorer_follows_its_controls(page):
    page.evaluate("() => window.jupyterapp.commands.execute('notebook:run-all-cells')")
    page.wait_for_function("() => { const s = (" + NOTEBOOK_STATE_JS + ")(); return s.kernel === 'idle' && "
                           "(s.cells.every(c => c.count !== null) || s.cells.some(c => c.errors.length > 0)); }",
                           timeout=RUN_ALL_MS, polling=500)
    state = _state(page)
    errors = [(c["index"], c["errors"]) for c in state["cells"] if c["errors"]]
    assert not errors, f"cells raised in JupyterLab: {errors}"
    assert all(c["count"] for c in state["cells"])

    first = _wait_new_image(page, None)
    box = page.locator(".jp-Notebook .widget-vbox").filter(has=page.locator(".widget-image")).first
    h_control = box.locator(".widget-slider, .widget-hslider").filter(
        has=page.locator(".widget-label", has_text="h")).first
    readout = h_control.locator(".widget-readout")
    readout.click()
    page.keyboard.press("Control+A")
    page.keyboard.type(str(NEW_H))
    page.keyboard.press("Enter")
    after_h = _wait_new_image(page, first)
    assert after_h != first

    box.locator("button.widget-toggle-button", has_text=NEW_SCHEME).click()
    after_scheme = _wait_new_image(page, after_h)
    assert after_scheme != after_h

    pressed = box.locator("button.widget-toggle-button.mod-active").inner_text().strip()
    shown_h = float(readout.inner_text().strip())
    report = page.evaluate(KERNEL_EXEC_JS, KERNEL_REPORT)
    kernel = json.loads(report.strip().splitlines()[-1])
    assert kernel["executable"] == sys.executable, "the notebook did not run in the project's kernel"
    assert pressed == NEW_SCHEME == kernel["scheme"]
    assert abs(shown_h - NEW_H) < 1e-9 and abs(kernel["asked"] - NEW_H) < 1e-9
    assert kernel["ok"] and kernel["png"] == after_scheme, "the figure shown is not the kernel's current run"

    example = fd.examples.paper_example()
    assert kernel["example"] == example.name
    explorer = fd.widgets.Explorer(example, draw=False)
    assert kernel["h"] == explorer.snap(shown_h)
    here = explorer.compute(h=shown_h, scheme=pressed)
    assert here.ok and abs(here.info["max_error"] - kernel["max_error"]) <= 1e-9 * here.info["max_error"]
    assert not page.page_errors, f"page errors in JupyterLab: {page.page_errors}"
