"""The rendered book, read in a real browser, offline.

Every page of ``_build/html`` is opened in headless Chromium (Debian's package, driven by
Playwright; ``make test`` installs both) at 1280 px, as a reader would, from a server on
127.0.0.1; every request to any other host is aborted, so a CDN dependency fails here. The test
waits for signals the page gives, never for the network to fall quiet: the ``load`` event, then
``document.fonts.ready`` and MathJax's ``startup.promise`` (it must be the local copy that
``make`` installs), and for the explorer its own ready flag. Then the page must show:

- math: no MathJax error node and no undefined macro;
- no display equation wider than its box (so none is clipped next to its equation number), at
  1280 px and again at 800 px; no inline formula cut off at any width, 390 px included (one wider
  than its line must sit in a box that scrolls);
- no code cell and no code block that scrolls sideways: every line of code fits the column;
- no table and no cell output wider than the text column, and nothing else in the column that
  scrolls sideways without a visible scrollbar; at no width does the page itself scroll sideways;
  a printed output may wrap (book/_css/book.css), but only between words, never inside a
  number or a word; a table cell never wraps inside a number;
- no comma, colon, full stop or closing bracket at the start of a line after inline math;
- every image loaded and described by a real alt text (not a file name), none distorted (at
  any width), and none shown at less than 70 % of its intended width (the labels would be too
  small to read: the figures are made for the column), and no text of a figure smaller than
  ``MIN_FIGURE_TEXT_PX`` at each width (the PNG records the height of its smallest text, in its
  own pixels; the page shows it scaled by the width shown over the PNG's width);
- no raw TeX (``\\(``, ``\\[``, ``$$``, ``\\macro``, ``$x$``) in visible text outside math and code;
- no saved widget state and no widget manager (frozen controls that look live are a defect);
- no console message or page error, except the upstream noise listed in ``ALLOWED_NOISE``;
- every internal link resolves to a file, and every ``#anchor`` to an element id there.

A full-page screenshot of each page is saved under ``_build/screenshots/`` (and at 800 px and
390 px, a phone, under ``_build/screenshots/800/`` and ``_build/screenshots/390/``), to be
looked at by a person. The search page, given a query, must show result snippets without raw TeX.

The book is built once per session by the ``built_book`` fixture (tests/conftest.py); with
``--built-book`` the test checks an existing ``_build/html`` instead.
"""

from __future__ import annotations

import functools
import html.parser
import os
import re
import shutil
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import unquote, urlparse

import base64
import io

import pytest
import yaml
from PIL import Image

from fldisc.plots import SMALLEST_TEXT_KEY

ROOT = Path(__file__).resolve().parents[1]
CHECKS_JS = (Path(__file__).parent / "browser_checks.js").read_text(encoding="utf-8")
MATHJAX_VERSION = "3.2.2"            # the version that `make` installs into _mathjax/ (Makefile)
#: The reader's window; at 800 px display equations are checked again, at 390 px (a phone) the
#: page is only photographed.
WIDTHS = (1280, 800, 390)
EQUATION_WIDTHS = (1280, 800)
MIN_IMAGE_SCALE = 0.7
#: The smallest text a figure may show, in CSS px, at each window width: 10 px at 1280 px, and
#: on a phone (390 px) 9 px.
MIN_FIGURE_TEXT_PX = {1280: 10.0, 800: 10.0, 390: 9.0}

#: Console messages and page errors that every Jupyter Book 1.x page produces, with their cause.
#: Anything else that the console or the page reports fails the test.
ALLOWED_NOISE = [
    (re.compile(r"Got invalid theme mode: \. Resetting to auto\."),
     "pydata-sphinx-theme 0.17 on a first visit, when localStorage holds no theme mode yet"),
]


def _chromium() -> str | None:
    for candidate in (os.environ.get("FLDISC_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium"),
                      shutil.which("chromium-browser")):
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return candidate
    return None


def _unavailable(reason: str):
    """Skip where the browser cannot be installed; in CI (``CI`` set) that is a failure."""
    if os.environ.get("CI"):
        pytest.fail(f"browser test cannot run in CI: {reason}")
    pytest.skip(reason)


def _pages() -> list[str]:
    """The pages the book must have: every _toc.yml entry, and the pages Sphinx adds."""
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text(encoding="utf-8"))
    found: list[str] = []

    def walk(node):
        if isinstance(node, dict):
            for key, value in node.items():
                if key in ("root", "file") and isinstance(value, str):
                    found.append(re.sub(r"\.(ipynb|md)$", "", value))
                else:
                    walk(value)
        elif isinstance(node, list):
            for item in node:
                walk(item)

    walk(toc)
    return found + ["genindex", "search"]


PAGES = _pages()


# ---------------------------------------------------------------------------------------------
# Fixtures: a loopback server for the built book, and one Chromium for the session.
# ---------------------------------------------------------------------------------------------

@pytest.fixture(scope="session")
def html_dir(built_book) -> Path:
    html = built_book.html
    if not (html / "index.html").is_file():
        pytest.fail(f"no built book in {html}: {built_book.summary()}")
    return html


@pytest.fixture(scope="session")
def server(html_dir):
    class Quiet(SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(html_dir)))
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


@pytest.fixture(scope="session")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("Playwright is not installed (`make test` installs it: the test extra, pinned in constraints.txt)")
    chromium = _chromium()
    if chromium is None:
        _unavailable("Chromium not found at /usr/bin/chromium (`make test` installs Debian's `chromium` "
                     "with apt-get when it runs as root; elsewhere install it or set FLDISC_CHROMIUM)")
    manager = sync_playwright().start()
    try:
        # Playwright hides scrollbars in headless mode; a reader's browser shows them, and whether
        # a code cell's scrollbar is visible is one of the checks.
        browser = manager.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--disable-gpu"],
                                          ignore_default_args=["--hide-scrollbars"])
    except Exception as exc:  # a broken install is a failure, not a skip
        manager.stop()
        pytest.fail(f"cannot launch {chromium}: {exc}")
    yield browser
    browser.close()
    manager.stop()


@pytest.fixture(scope="session")
def screenshots(html_dir) -> Path:
    out = html_dir.parent / "screenshots"
    shutil.rmtree(out, ignore_errors=True)
    for width in WIDTHS[1:]:
        (out / str(width)).mkdir(parents=True)
    return out


# ---------------------------------------------------------------------------------------------
# Reading one page
# ---------------------------------------------------------------------------------------------

class _Ids(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.ids: set[str] = set()

    def handle_starttag(self, tag, attrs):
        for key, value in attrs:
            if key == "id" or (tag == "a" and key == "name"):
                self.ids.add(value)


@functools.lru_cache(maxsize=None)
def _ids_in(path: Path) -> frozenset[str]:
    parser = _Ids()
    parser.feed(path.read_text(encoding="utf-8", errors="replace"))
    return frozenset(parser.ids)


def _noise(text: str) -> bool:
    return any(pattern.search(text) for pattern, _cause in ALLOWED_NOISE)


#: How long one page may take to load and typeset (milliseconds). A passing run never waits for
#: it: every wait ends on a signal of the page. It bounds a page that never gives the signal, on
#: a machine whose two cores are shared by several builds (a formula-heavy chapter has been seen
#: to take minutes there).
PAGE_TIMEOUT_MS = 600_000

#: Resolves once the fonts are loaded and MathJax (where the page has it) has typeset the page;
#: rejects with a message after ``timeout`` ms.
_READY_JS = """async (timeout) => {
    const ready = (async () => {
        await document.fonts.ready;
        if (window.MathJax && MathJax.startup && MathJax.startup.promise) await MathJax.startup.promise;
    })();
    const late = new Promise((_, reject) => setTimeout(
        () => reject(new Error(`fonts or MathJax not ready after ${timeout} ms`)), timeout));
    await Promise.race([ready, late]);
}"""

#: Resolves after the next two frames: a layout change (a new window width) has been applied.
_SETTLED_JS = "() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)))"


def _open(page, url: str) -> None:
    """Go to ``url`` and wait until it has loaded, its fonts are ready and its math typeset."""
    page.goto(url, wait_until="load")
    page.evaluate(_READY_JS, PAGE_TIMEOUT_MS)


def _resize(page, width: int) -> None:
    page.set_viewport_size({"width": width, "height": 900})
    page.evaluate(_SETTLED_JS)


def _visit(browser, server: str, page_name: str, shots: Path) -> dict:
    """Open one page at each width; return the measurements and what the console reported."""
    context = browser.new_context(viewport={"width": WIDTHS[0], "height": 900}, service_workers="block")
    # Generous: a page with a thousand formulas takes seconds to typeset, and much longer on a
    # loaded machine (CI shares its cores); a passing run never waits for these.
    context.set_default_timeout(PAGE_TIMEOUT_MS)
    context.set_default_navigation_timeout(PAGE_TIMEOUT_MS)
    page = context.new_page()
    events: dict[str, list] = {"console": [], "pageerror": [], "blocked": [], "failed": [], "http": []}

    def route(r):
        if r.request.url.startswith(server + "/"):
            r.continue_()
        else:
            events["blocked"].append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.on("console", lambda m: m.type in ("error", "warning") and events["console"].append(f"{m.type}: {m.text}"))
    page.on("pageerror", lambda e: events["pageerror"].append(str(e)))
    page.on("requestfailed", lambda r: r.url.startswith(server) and events["failed"].append(r.url))
    page.on("response", lambda r: r.status >= 400 and events["http"].append(f"{r.status} {r.url}"))
    try:
        _open(page, f"{server}/{page_name}.html")
        reports = {}
        for width in WIDTHS:
            _resize(page, width)
            reports[width] = page.evaluate(CHECKS_JS, {"minScale": MIN_IMAGE_SCALE})
            name = page_name.replace("/", "__") + ".png"
            page.screenshot(path=str(shots / name if width == WIDTHS[0] else shots / str(width) / name),
                            full_page=True)
    finally:
        context.close()
    return {"reports": reports, "events": events}


def _problems(result: dict, html_dir: Path, server: str) -> list[str]:
    main = result["reports"][WIDTHS[0]]  # the checks that need one width; equations are checked at each
    ev = result["events"]
    out: list[str] = []

    def add(kind, items, fmt=str):
        for item in items:
            out.append(f"{kind}: {fmt(item)}")

    # MathJax: the local copy, finished, no errors.
    if main["mathjax"] is None:
        if main["mathCount"] or re.search(r'class="math', (html_dir / (main["url"].lstrip("/"))).read_text()):
            out.append("math on the page but MathJax did not load")
    else:
        mj = main["mathjax"]
        if mj["version"] != MATHJAX_VERSION:
            out.append(f"MathJax {mj['version']} loaded, expected the local {MATHJAX_VERSION}")
        if len(mj["scripts"]) != 1 or not mj["scripts"][0].startswith(server + "/_static/mathjax/"):
            out.append(f"MathJax must be one local script under _static/mathjax/, got {mj['scripts']}")
    add("MathJax error", main["mathErrors"])
    for width in EQUATION_WIDTHS:
        rep = result["reports"][width]
        add(f"clipped display equation at {width} px (column {rep['columnWidth']} px)", rep["clippedEquations"],
            lambda e: f"({e['label']}) in '{e['section']}': math {e['mathWidth']} px in a {e['boxWidth']} px box: {e['tex']}")
    for width in WIDTHS:
        add(f"inline math cut off at {width} px", result["reports"][width]["clippedInline"],
            lambda e: f"in '{e['section']}': math {e['mathWidth']} px with {e['boxWidth']} px of room: {e['tex']}")
        add(f"page scrolls sideways at {width} px", result["reports"][width]["pageOverflow"],
            lambda o: f"<{o['tag']}> in '{o['section']}' reaches {o['right']} px in a {o['viewport']} px window: "
                      f"{o['text']!r}")
        add(f"figure text smaller than {MIN_FIGURE_TEXT_PX[width]:g} px at {width} px",
            _small_figure_text(result["reports"][width]["figures"], html_dir, server, MIN_FIGURE_TEXT_PX[width]))
    add(f"table wider than the column ({main['columnWidth']} px)", main["wideTables"],
        lambda t: f"in '{t['section']}': {t['width']} px, columns {t['columns']}")
    add(f"output wider than the column ({main['columnWidth']} px)", main["wideOutputs"],
        lambda o: f"in '{o['section']}': {o['scrollWidth']} px in {o['width']} px: {o['longestLine']!r}")
    add("printed output wrapped inside a word or number", main["brokenWords"],
        lambda b: f"in '{b['section']}': {b['at']!r}")
    for width in (WIDTHS[0], WIDTHS[-1]):
        add(f"number split across lines in a table at {width} px", result["reports"][width]["splitInTables"],
            lambda b: f"in '{b['section']}': {b['token']!r} in {b['at']!r}")
    add("punctuation starts a line after inline math", main["punctuationAfterMath"],
        lambda b: f"in '{b['section']}': {b['punctuation']!r} after {b['tex']!r}")
    add(f"code scrolls sideways at {WIDTHS[0]} px", main["wideCode"],
        lambda c: f"{c['kind']} in '{c['section']}': a line of {c['chars']} characters "
                  f"({c['scrollWidth']} px in {c['width']} px): {c['line']!r}")
    add("content hidden sideways (no visible scrollbar)", main["hiddenOverflow"],
        lambda o: f"<{o['tag']} class='{o['cls']}'> in '{o['section']}': {o['scrollWidth']} px in {o['width']} px: {o['text']!r}")
    add("image not loaded", main["brokenImages"])
    for width in WIDTHS:
        add(f"image distorted at {width} px", result["reports"][width]["distortedImages"],
            lambda i: f"{i['src']} in '{i['section']}': {i['natural']} px shown at {i['shown']} px")
    add("image without a real alt text", main["imagesWithoutAlt"],
        lambda i: f"{i['src']} in '{i['section']}': alt {i['alt']!r}")
    add(f"image shrunk below {MIN_IMAGE_SCALE:.0%} (labels unreadable)", main["tinyImages"],
        lambda i: f"{i['src']} in '{i['section']}': {i['natural']} px shown at {i['shown']} px")
    add("raw TeX in visible text", main["rawTex"], lambda r: f"{r['text']!r} in <{r['in']}> in '{r['section']}'")
    add("widget in the HTML", main["widgets"])

    add("request to another host (blocked)", ev["blocked"])
    add("request failed", ev["failed"])
    add("HTTP error", ev["http"])
    add("console", [m for m in ev["console"] if not _noise(m)])
    add("page error", [m for m in ev["pageerror"] if not _noise(m)])

    # Links: internal ones must resolve to a file, and their #anchor to an id in it.
    here = html_dir / main["url"].lstrip("/")
    for link in main["links"]:
        href = link["href"]
        if not href.startswith(server + "/"):
            continue
        parsed = urlparse(href)
        target = html_dir / unquote(parsed.path).lstrip("/")
        if parsed.path.endswith("/"):
            target = target / "index.html"
        if not target.is_file():
            out.append(f"broken link: {link['text']!r} -> {parsed.path}")
            continue
        anchor = unquote(parsed.fragment)
        if anchor and target.suffix == ".html":
            ids = set(main["ids"]) if target == here else _ids_in(target)
            if anchor not in ids:
                out.append(f"broken anchor: {link['text']!r} -> {parsed.path}#{anchor}")
    return out


@functools.lru_cache(maxsize=None)
def _smallest_text_px(src: str, html_dir: Path, server: str) -> float | None:
    """The height of the smallest text of a figure in its PNG's pixels, as the PNG records it
    (None when it records none: not a figure of fldisc.plots)."""
    if src.startswith("data:"):
        data = io.BytesIO(base64.b64decode(src.split(",", 1)[1]))
    else:
        data = html_dir / unquote(urlparse(src).path).lstrip("/")
    with Image.open(data) as im:
        value = im.info.get(SMALLEST_TEXT_KEY)
    return None if value is None else float(value)


def _small_figure_text(figures: list[dict], html_dir: Path, server: str, bound: float) -> list[str]:
    """The figures of cell outputs whose smallest text is shown below ``bound`` CSS px."""
    out = []
    for fig in figures:
        name = fig["src"] if not fig["src"].startswith("data:") else "an inline image"
        text = _smallest_text_px(fig["src"], html_dir, server)
        if text is None:
            out.append(f"{name} ({fig['alt']!r}) in '{fig['section']}' records no text size")
        elif text * fig["shown"] / fig["natural"] < bound - 0.05:  # the PNG rounds to 0.01 of its px
            out.append(f"{name} ({fig['alt']!r}) in '{fig['section']}': "
                       f"{text * fig['shown'] / fig['natural']:.1f} px (PNG {fig['natural']} px shown at "
                       f"{fig['shown']:.0f} px)")
    return out


# ---------------------------------------------------------------------------------------------
# Tests
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("page_name", PAGES)
def test_page_reads_well_in_a_browser(page_name, browser, server, html_dir, screenshots):
    if not (html_dir / f"{page_name}.html").is_file():
        pytest.fail(f"{page_name}.html was not built")
    result = _visit(browser, server, page_name, screenshots)
    problems = _problems(result, html_dir, server)
    main = result["reports"][WIDTHS[0]]
    summary = (f"{page_name}: {main['mathCount']} formulas, {main['displayCount']} display equations, "
               f"{len(main['links'])} links, column {main['columnWidth']} px "
               f"(at 800 px: {result['reports'][800]['columnWidth']} px, "
               f"at 390 px: {result['reports'][390]['columnWidth']} px)")
    print(summary)
    assert not problems, summary + "\n  " + "\n  ".join(problems)


def test_every_built_page_is_checked(html_dir):
    built = {p.relative_to(html_dir).with_suffix("").as_posix() for p in html_dir.rglob("*.html")
             if not p.relative_to(html_dir).parts[0].startswith("_")}
    assert built - {"index"} == set(PAGES), "pages built but not checked, or checked but not built"


#: Raw TeX as a search snippet would show it: delimiters, a macro, or a $...$ span.
_RAW_TEX = re.compile(r"\\[()\[\]]|\$\$|\\[A-Za-z]{2,}|\$[^$\s][^$]{0,80}\$")


def test_search_snippets_show_no_raw_tex(browser, server):
    """The search page, asked for words of formula-heavy chapters, lists results whose snippets
    are text, not TeX source (book/_css/book.js takes them from the page without its math)."""
    context = browser.new_context(viewport={"width": WIDTHS[0], "height": 900}, service_workers="block")
    context.set_default_timeout(PAGE_TIMEOUT_MS)
    page = context.new_page()
    page.route("**/*", lambda r: r.continue_() if r.request.url.startswith(server + "/") else r.abort())
    try:
        for query in ("linearizable", "distribution involutive"):
            _open(page, f"{server}/search.html?q={query.replace(' ', '+')}")
            page.wait_for_function("() => document.querySelectorAll('ul.search li p.context').length > 2 "
                                   "&& /found|Found|complete/.test(document.querySelector('#search-results')"
                                   ".textContent)", timeout=PAGE_TIMEOUT_MS)
            snippets = page.eval_on_selector_all("ul.search li p.context", "ps => ps.map((p) => p.textContent)")
            tex = [s for s in snippets if _RAW_TEX.search(s)]
            assert not tex, f"{query!r}: {len(tex)} of {len(snippets)} snippets show TeX, e.g. {tex[0][:200]!r}"
    finally:
        context.close()


def test_index_redirects_to_the_first_page(browser, server):
    context = browser.new_context()
    page = context.new_page()
    page.route("**/*", lambda r: r.continue_() if r.request.url.startswith(server + "/") else r.abort())
    page.goto(f"{server}/index.html")
    page.wait_for_url(f"{server}/{PAGES[0]}.html")
    context.close()


# ---------------------------------------------------------------------------------------------
# The kernel-free explorer (fldisc.widgets.static_explorer) of chapter 6
# ---------------------------------------------------------------------------------------------

EXPLORER_PAGE = "book/06_simulation"
EXPLORER_JS = (Path(__file__).parent / "explorer_checks.js").read_text(encoding="utf-8")
PAGE_WEIGHT_LIMIT = 6_000_000        # bytes: the page's HTML and everything it loads (figures at 2x)


def _explorer_state(page, root) -> dict:
    return page.evaluate("""(root) => ({
        paths: [...root.querySelectorAll('.fldisc-sx-panels svg path')].map((p) => p.getAttribute('d')),
        h: root.querySelector('.fldisc-sx-hvalue').textContent,
        x0: root.querySelector('.fldisc-sx-x0').textContent,
        status: root.querySelector('.fldisc-sx-status').textContent,
        valueText: root.querySelector('input[type="range"]').getAttribute('aria-valuetext'),
        message: getComputedStyle(root.querySelector('div.fldisc-sx-message')).display === 'none'
                 ? null : root.querySelector('div.fldisc-sx-message').textContent})""", root.element_handle())


def test_the_kernel_free_explorer_responds_to_every_control(browser, server, html_dir, screenshots):
    """Chapter 6's HTML explorer, as a reader uses it: each control (the h slider by keyboard, a
    scheme button, an initial-state button) changes the drawing — the SVG path data and the h
    shown, and announced (aria-valuetext) — and a run above the stability bound shows its
    sentence above its trajectory up to the failure; every stored run, driven through the
    controls, is drawn with finite paths, axes and legends inside the box, with its sentence
    when it failed. When the window jumps across the theme's 960 px breakpoint the panels are
    redrawn at the new width, not squashed. The page (HTML and every file it loads) weighs at
    most 6 MB, and the console stays clean."""
    context = browser.new_context(viewport={"width": WIDTHS[0], "height": 900}, service_workers="block")
    context.set_default_timeout(PAGE_TIMEOUT_MS)
    context.set_default_navigation_timeout(PAGE_TIMEOUT_MS)
    page = context.new_page()
    loaded, problems = [], []
    page.route("**/*", lambda r: r.continue_() if r.request.url.startswith(server + "/") else
               (problems.append(f"request to another host: {r.request.url}"), r.abort()))
    page.on("requestfinished", lambda r: loaded.append(r.url))
    page.on("console", lambda m: m.type in ("error", "warning") and not _noise(m.text)
            and problems.append(f"console {m.type}: {m.text}"))
    page.on("pageerror", lambda e: not _noise(str(e)) and problems.append(f"page error: {e}"))
    try:
        _open(page, f"{server}/{EXPLORER_PAGE}.html")
        roots = page.locator(".fldisc-sx")
        assert roots.count() == 1, "chapter 6 must show exactly one kernel-free explorer"
        root = roots.first
        page.wait_for_selector('.fldisc-sx[data-state="ready"]', state="attached")
        root.scroll_into_view_if_needed()
        first = _explorer_state(page, root)
        assert first["message"] is None and len(first["paths"]) == 5 + 2 + 1, first
        assert first["h"] == "h = 0.01 (1000 steps)" and "lifted forward" in first["status"]
        assert first["valueText"] == "h = 0.01"

        # the slider, by keyboard as a reader moves it: one step down, then back
        slider = root.locator('input[type="range"]')
        slider.focus()
        page.keyboard.press("ArrowLeft")
        moved = _explorer_state(page, root)
        assert moved["h"] == "h = 0.005624 (1778 steps)", moved["h"]
        assert moved["valueText"] == "h = 0.005624"
        assert all(a != b for a, b in zip(first["paths"], moved["paths"])), "moving h must redraw every line"
        page.keyboard.press("ArrowRight")
        assert _explorer_state(page, root)["paths"] == first["paths"]

        # the scheme buttons
        root.get_by_role("button", name="lifted midpoint").click()
        midpoint = _explorer_state(page, root)
        assert midpoint["paths"] != first["paths"] and midpoint["h"] == first["h"]
        assert "lifted midpoint" in midpoint["status"] and "h* = 0.2" in midpoint["status"]
        assert root.get_by_role("button", name="lifted midpoint").get_attribute("aria-pressed") == "true"

        # the initial-state buttons
        root.get_by_role("button", name="plant state × 2").click()
        other = _explorer_state(page, root)
        assert other["paths"] != midpoint["paths"] and other["x0"] != midpoint["x0"]
        assert "x₁ = 1" in other["x0"]

        # above the stability bound: the stored sentence, above the run up to its failure
        slider.focus()
        page.keyboard.press("End")
        big = _explorer_state(page, root)
        assert big["h"] == "h = 1 (10 steps)"
        assert big["message"] and ("diverged" in big["message"] or "left the domain" in big["message"])
        assert "above the largest stable step h* = 0.2" in big["message"]
        page.keyboard.press("Home")
        assert _explorer_state(page, root)["h"] == "h = 0.001 (10000 steps)"

        # every stored run, through the controls
        report = page.evaluate(EXPLORER_JS, root.element_handle())
        views = report["views"]
        assert len(report["hs"]) >= 12 and len(report["schemes"]) == 3 and len(report["x0s"]) >= 6
        assert len(views) == len(report["hs"]) * 3 * len(report["x0s"])
        assert any(x.startswith("near the singular set") for x in report["x0s"])
        drawn = partial = 0
        for v in views:
            where = f"{report['schemes'][v['scheme']]}, {report['x0s'][v['x0']]}, h = {report['hs'][v['h']]}"
            assert v["pressed"] == [v["scheme"], v["x0"]], where
            assert v["hText"].startswith("h = ") and f"({report['steps'][v['h']]} steps)" in v["hText"], where
            assert v["valueText"] == v["hText"].split(" (")[0], where
            if v["stored"]:
                assert v["message"] == v["stored"], where
                partial += v["partial"]
                if not v["partial"]:
                    assert not v["paths"], where
                    continue
            else:
                assert v["message"] is None, where
            drawn += 1
            assert v["panels"] == 3 and v["axisLabels"] == 3, where
            assert len(v["paths"]) == report["nStates"] + report["nControls"] + 1, where
            assert all(d and d.startswith("M") and "NaN" not in d and "Infinity" not in d for d in v["paths"]), where
            assert v["legends"][:report["nStates"]] == report["states"] and v["wide"] == 0, where
        assert drawn > len(views) // 2
        stored = sum(bool(v["stored"]) for v in views)
        assert stored > partial > stored // 2, (stored, partial)  # failures show how they failed
        # failures above the bound, drawings at the paper's step
        j_paper = report["hs"].index(0.01)
        assert all(not v["stored"] for v in views if v["h"] == j_paper)
        assert all(v["stored"] for v in views if v["h"] == len(report["hs"]) - 1)

        # nothing sticks out of the explorer's box at any width, and after a jump across the
        # theme's 960 px breakpoint the panels fill the box again (their SVG is drawn at the new
        # width, not scaled from the old one), without a click; screenshots to look at
        root.get_by_role("button", name="the example's ξ(0)").click()
        for width in WIDTHS + (1280,):
            _resize(page, width)
            page.wait_for_function("""(root) => {
                const svg = root.querySelector('.fldisc-sx-panels svg');
                const box = root.querySelector('.fldisc-sx-panels').clientWidth;
                return svg && Number(svg.getAttribute('width')) === Math.max(280, Math.floor(box));
            }""", arg=root.element_handle(), timeout=PAGE_TIMEOUT_MS)
            fit = page.evaluate("""(root) => {
                const r = root.getBoundingClientRect(), col = document.querySelector('article.bd-article');
                const c = col.getBoundingClientRect();
                const out = [...root.querySelectorAll('*')].filter((e) => {
                    const b = e.getBoundingClientRect();
                    return b.width > 0 && (b.right > r.right + 1 || b.left < r.left - 1);
                }).map((e) => e.tagName + '.' + e.getAttribute('class'));
                return {out, inColumn: r.left >= c.left - 1 && r.right <= c.right + 1,
                        svgWidth: root.querySelector('svg').getBoundingClientRect().width, width: r.width,
                        svgHeight: root.querySelector('svg').getBoundingClientRect().height};
            }""", root.element_handle())
            assert fit["inColumn"] and not fit["out"], (width, fit)
            assert fit["svgWidth"] <= fit["width"], (width, fit)
            assert fit["svgHeight"] >= 150, (width, fit)  # drawn at its height, not squashed
            root.screenshot(path=str(screenshots / f"explorer_{width}.png"))
    finally:
        context.close()

    weight = 0
    for url in set(loaded):
        path = html_dir / unquote(urlparse(url).path).lstrip("/")
        assert path.is_file(), f"loaded {url}, which is not a file of the built book"
        weight += path.stat().st_size
    assert 0 < weight <= PAGE_WEIGHT_LIMIT, f"chapter 6 weighs {weight / 1e6:.2f} MB (limit 6 MB)"
    print(f"{EXPLORER_PAGE}: {len(views)} stored runs, {drawn} drawn; page weight {weight / 1e6:.2f} MB "
          f"in {len(set(loaded))} files")
    assert not problems, "\n".join(problems)
