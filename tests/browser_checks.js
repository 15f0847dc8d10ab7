// What tests/test_browser.py measures on one rendered page of the book, in the page itself.
//
// Called by Playwright as `page.evaluate(source, options)` once the page has loaded, its fonts are
// ready and MathJax 3 has typeset it (tests/test_browser.py waits for these signals); it returns
// plain data (no verdicts): the test decides.
// options: {minScale}: an image shown at less than this fraction of its intended width (its CSS
// width in px, else its natural width) is "tiny".
async (options) => {
  const TOL = 1;  // px of rounding slack in every width comparison
  const column = document.querySelector("article.bd-article") || document.querySelector("main") || document.body;
  const colRect = column.getBoundingClientRect();
  const colStyle = getComputedStyle(column);
  const colLeft = colRect.left + parseFloat(colStyle.paddingLeft);
  const colRight = colRect.right - parseFloat(colStyle.paddingRight);
  const report = {
    url: location.pathname,
    title: document.title,
    columnWidth: Math.round(colRight - colLeft),
    mathjax: null,
    mathCount: 0,
    displayCount: 0,
    mathErrors: [],
    clippedEquations: [],
    clippedInline: [],
    wideTables: [],
    wideOutputs: [],
    brokenWords: [],
    splitInTables: [],
    punctuationAfterMath: [],
    wideCode: [],
    imagesWithoutAlt: [],
    distortedImages: [],
    hiddenOverflow: [],
    tinyImages: [],
    figures: [],
    pageOverflow: [],
    brokenImages: [],
    rawTex: [],
    widgets: [],
    links: [],
    ids: [],
  };

  const short = (s, n = 160) => (s || "").replace(/\s+/g, " ").trim().slice(0, n);
  const where = (el) => {
    // The nearest section heading above an element, to say where a problem is.
    const sec = el.closest("section");
    const h = sec && sec.querySelector("h1, h2, h3, h4");
    return h ? short(h.textContent.replace(/#$/, ""), 80) : "";
  };
  const visible = (el) => el.checkVisibility ? el.checkVisibility({checkOpacity: true, checkVisibilityCSS: true})
                                               : el.offsetParent !== null;

  // ---- MathJax: finished, version, errors --------------------------------------------------
  const texOf = new Map();
  if (window.MathJax && MathJax.startup && MathJax.startup.promise) {
    await MathJax.startup.promise;
    report.mathjax = {version: MathJax.version,
                      scripts: [...document.scripts].map((s) => s.src).filter((s) => /mathjax/i.test(s))};
    for (const item of MathJax.startup.document.math) {
      report.mathCount += 1;
      if (item.typesetRoot) texOf.set(item.typesetRoot, item.math);
      const problems = [];
      if (item.root && item.root.walkTree) {
        item.root.walkTree((node) => {
          if (node.isKind("merror")) problems.push("merror");
          if (node.isKind("mtext") && node.attributes.get("mathcolor") === "red") {
            problems.push("undefined macro " + (node.childNodes[0] && node.childNodes[0].text || ""));
          }
        });
      }
      if (problems.length) report.mathErrors.push({tex: short(item.math), problems});
    }
  }
  for (const el of document.querySelectorAll("mjx-merror")) {
    report.mathErrors.push({tex: short(texOf.get(el.closest("mjx-container")) || el.textContent), problems: ["mjx-merror node"]});
  }

  // ---- Display equations: the typeset math must fit its box, and the box the column ---------
  for (const box of column.querySelectorAll('mjx-container[display="true"]')) {
    if (!visible(box)) continue;
    report.displayCount += 1;
    const math = box.querySelector("mjx-math");
    if (!math) continue;
    const m = math.getBoundingClientRect();
    const b = box.getBoundingClientRect();
    const eqno = box.parentElement && box.parentElement.querySelector(":scope > .eqno");
    const clipped = m.width > box.clientWidth + TOL || box.scrollWidth > box.clientWidth + TOL
      || m.left < b.left - TOL || m.right > b.right + TOL || b.right > colRight + TOL;
    if (clipped) {
      report.clippedEquations.push({
        label: eqno ? short(eqno.textContent.replace(/[#()]/g, "")) : "",
        section: where(box),
        mathWidth: Math.round(m.width), boxWidth: box.clientWidth,
        tex: short(texOf.get(box) || "", 200),
      });
    }
  }

  // ---- Inline math is never cut off: where it is wider than the room it has, it must sit in a -
  // ---- box that scrolls (book.js gives a formula wider than its line one); otherwise it must -
  // ---- end inside the column and inside every ancestor that clips its content.              -
  for (const box of column.querySelectorAll('mjx-container:not([display="true"])')) {
    const math = box.querySelector("mjx-math");
    if (!math || !visible(box)) continue;
    const m = math.getBoundingClientRect();
    let clipper = null;
    let scrolls = false;
    for (let el = box; el && el !== column; el = el.parentElement) {
      const ox = getComputedStyle(el).overflowX;
      if (/(auto|scroll)/.test(ox)) { scrolls = el.getBoundingClientRect().right <= colRight + TOL; break; }
      if (/(hidden|clip)/.test(ox) && m.right > el.getBoundingClientRect().right + TOL) { clipper = el; break; }
    }
    if (!scrolls && (clipper || m.right > colRight + TOL || m.left < colLeft - TOL)) {
      const room = clipper ? clipper.getBoundingClientRect().right : colRight;
      report.clippedInline.push({section: where(box), mathWidth: Math.round(m.width),
                                 boxWidth: Math.round(room - Math.max(m.left, colLeft)),
                                 tex: short(texOf.get(box) || "", 120)});
    }
  }

  // ---- Tables must fit the column (no horizontal scrolling, no hidden columns) -------------
  for (const table of column.querySelectorAll("table")) {
    if (!visible(table)) continue;
    const t = table.getBoundingClientRect();
    let scroller = table.parentElement;
    while (scroller && scroller !== column && !/(auto|scroll|hidden|clip)/.test(getComputedStyle(scroller).overflowX)) {
      scroller = scroller.parentElement;
    }
    const hidden = scroller && scroller !== column && scroller.scrollWidth > scroller.clientWidth + TOL;
    if (t.width > colRight - colLeft + TOL || t.right > colRight + TOL || hidden) {
      const head = [...table.querySelectorAll("th")].map((th) => short(th.textContent, 30));
      report.wideTables.push({section: where(table), width: Math.round(t.width), columns: head});
    }
  }

  // ---- Cell outputs (printed text, HTML, images) must fit the column -----------------------
  for (const out of column.querySelectorAll(".cell_output pre, .cell_output .output")) {
    if (!visible(out)) continue;
    const r = out.getBoundingClientRect();
    if (out.scrollWidth > out.clientWidth + TOL || r.right > colRight + TOL) {
      const line = (out.textContent || "").split("\n").reduce((a, b) => (b.length > a.length ? b : a), "");
      report.wideOutputs.push({section: where(out), scrollWidth: out.scrollWidth, width: out.clientWidth,
                               longestLine: short(line, 200)});
    }
  }

  // ---- Where a text wraps: [text around the wrap, the token cut] for every soft line break ----
  // ---- inside `el` that falls between two characters that are not spaces.                ----
  const range = document.createRange();
  const softBreaks = (el) => {
    const chars = [];  // [character, top of its box]; null tops separate lines and math
    const texts = document.createTreeWalker(el, NodeFilter.SHOW_TEXT);
    for (let node = texts.nextNode(); node; node = texts.nextNode()) {
      if (node.parentElement.closest("mjx-container")) { chars.push([" ", null]); continue; }
      for (let i = 0; i < node.nodeValue.length; i++) {
        const c = node.nodeValue[i];
        if (c === "\n") { chars.push([c, null]); continue; }
        range.setStart(node, i);
        range.setEnd(node, i + 1);
        const r = range.getClientRects()[0];
        chars.push([c, r ? r.top : null]);
      }
    }
    const out = [];
    for (let i = 1; i < chars.length; i++) {
      const [prev, prevTop] = chars[i - 1];
      const [cur, top] = chars[i];
      if (prevTop === null || top === null || !(top > prevTop + 2)) continue;  // no soft wrap here
      if (/\s/.test(prev) || /\s/.test(cur)) continue;                          // wrapped at a space
      let a = i - 1, b = i;
      while (a > 0 && !/\s/.test(chars[a - 1][0])) a--;
      while (b < chars.length - 1 && !/\s/.test(chars[b + 1][0])) b++;
      const token = chars.slice(a, b + 1).map((c) => c[0]).join("");
      const around = chars.slice(Math.max(0, i - 25), i + 15).map((c) => c[0]).join("");
      out.push([short(around.replace(/\n/g, " "), 60), token]);
    }
    return out;
  };

  // ---- Printed outputs may wrap, but only between words: never inside a number or a word ----
  for (const out of column.querySelectorAll(".cell_output pre")) {
    if (!visible(out)) continue;
    for (const [at] of softBreaks(out)) report.brokenWords.push({section: where(out), at});
  }

  // ---- A table cell may wrap between words, never inside a number ("3.62e-" / "02") ---------
  for (const cell of column.querySelectorAll("td, th")) {
    if (!visible(cell)) continue;
    for (const [at, token] of softBreaks(cell)) {
      if (/\d/.test(token)) report.splitInTables.push({section: where(cell), at, token: short(token, 40)});
    }
  }

  // ---- A comma, colon, full stop, semicolon or closing bracket never starts a line after ----
  // ---- inline math (the line breaks before the punctuation that belongs to the formula)  ----
  for (const span of column.querySelectorAll("span.math")) {
    const box = span.querySelector("mjx-container");
    const next = span.nextSibling;
    if (!box || !visible(box) || !next || next.nodeType !== Node.TEXT_NODE) continue;
    if (!/^[,.:;)\]]/.test(next.nodeValue)) continue;
    range.setStart(next, 0);
    range.setEnd(next, 1);
    const p = range.getClientRects()[0];
    const m = box.getBoundingClientRect();
    if (p && p.top > m.top + m.height / 2 && p.left < m.right - TOL) {
      report.punctuationAfterMath.push({section: where(span), tex: short(texOf.get(box) || "", 80),
                                        punctuation: next.nodeValue[0]});
    }
  }

  // ---- Every line of code fits the column: a code cell or a code block never scrolls ------
  for (const pre of column.querySelectorAll("div.highlight pre")) {
    if (!visible(pre) || pre.scrollWidth <= pre.clientWidth + TOL) continue;
    const lines = pre.textContent.split("\n");
    const longest = lines.reduce((a, b) => (b.length > a.length ? b : a), "");
    report.wideCode.push({section: where(pre), kind: pre.closest(".cell_input") ? "code cell" : "code block",
                          scrollWidth: pre.scrollWidth, width: pre.clientWidth, chars: longest.length,
                          line: short(longest, 120)});
  }

  // ---- Anything else in the column that scrolls sideways without a visible scrollbar, or ----
  // ---- sticks out of the column. (Code cells may scroll if their scrollbar shows.)        ----
  for (const el of column.querySelectorAll("*")) {
    // Checked above; a math span's scrollWidth also counts MathJax's hidden assistive MathML.
    if (el.closest("mjx-container, span.math, table, .cell_output, div.highlight")) continue;
    const style = getComputedStyle(el);
    if (style.display === "none" || style.position === "fixed") continue;
    const over = el.scrollWidth > el.clientWidth + TOL;
    const clips = /(auto|scroll|hidden|clip)/.test(style.overflowX);
    if (over && clips && el.clientWidth > 0) {
      const bar = el.offsetHeight - el.clientHeight - parseFloat(style.borderTopWidth) - parseFloat(style.borderBottomWidth);
      const scrolls = /(auto|scroll)/.test(style.overflowX);
      if (!(scrolls && bar > 0)) {
        report.hiddenOverflow.push({section: where(el), tag: el.tagName.toLowerCase(), cls: short(el.className, 60),
                                    scrollWidth: el.scrollWidth, width: el.clientWidth, text: short(el.textContent, 120)});
      }
    }
  }

  // ---- The page never scrolls sideways: what reaches past the window's right edge without ---
  // ---- an ancestor that clips or scrolls it (the theme's hidden sidebars do not count)     ---
  const viewport = document.documentElement.clientWidth;
  if (document.documentElement.scrollWidth > viewport + TOL) {
    const free = (el) => {
      for (let a = el.parentElement; a && a !== document.body; a = a.parentElement) {
        if (getComputedStyle(a).overflowX !== "visible") return false;
      }
      return true;
    };
    for (const el of column.querySelectorAll("*")) {
      const r = el.getBoundingClientRect();
      if (r.width > 0 && r.right > viewport + TOL && visible(el) && free(el)) {
        report.pageOverflow.push({section: where(el), tag: el.tagName.toLowerCase(), right: Math.round(r.right),
                                  viewport, text: short(el.textContent, 80)});
        if (report.pageOverflow.length >= 5) break;
      }
    }
    if (!report.pageOverflow.length) {
      report.pageOverflow.push({section: "", tag: "(outside the column)", right: document.documentElement.scrollWidth,
                                viewport, text: ""});
    }
  }

  // ---- Images: loaded, described, and not shrunk so much that their labels become unreadable -
  // A figure drawn at twice its resolution for sharp screens carries its CSS width (docutils
  // writes it as style="width: …px").
  const fileName = /^[\w./-]*\.(png|svg|jpe?g|gif|webp)$|[0-9a-f]{32,}/i;
  for (const img of document.querySelectorAll("img")) {
    if (!img.complete || img.naturalWidth === 0) {
      report.brokenImages.push(img.getAttribute("src"));
      continue;
    }
    if (!column.contains(img) || !visible(img)) continue;
    const alt = (img.getAttribute("alt") || "").trim();
    if (alt.length < 15 || fileName.test(alt) || alt === img.getAttribute("src")) {
      report.imagesWithoutAlt.push({src: img.getAttribute("src"), alt: short(alt, 80), section: where(img)});
    }
    const intended = parseFloat(img.style.width) || Number(img.getAttribute("width")) || img.naturalWidth;
    const shown = img.getBoundingClientRect().width;
    const scale = shown / intended;
    const r = img.getBoundingClientRect();
    if (r.height > 0 && Math.abs((r.width / r.height) / (img.naturalWidth / img.naturalHeight) - 1) > 0.02) {
      report.distortedImages.push({src: img.getAttribute("src"), section: where(img),
                                   natural: [img.naturalWidth, img.naturalHeight],
                                   shown: [Math.round(r.width), Math.round(r.height)]});
    }
    // A figure of a cell output: the test reads the height of its smallest text from the PNG
    // and scales it by the width shown over the PNG's width.
    if (img.closest(".cell_output")) {
      report.figures.push({src: img.currentSrc || img.src, natural: img.naturalWidth, shown: r.width,
                           alt: short(alt, 60), section: where(img)});
    }
    if (scale < options.minScale) {
      report.tinyImages.push({src: img.getAttribute("src"), natural: intended, shown: Math.round(shown),
                              scale: Math.round(scale * 100) / 100, section: where(img)});
    }
  }

  // ---- Raw TeX in visible text (outside typeset math and code) -----------------------------
  const texPattern = /\\\(|\\\)|\\\[|\\\]|\$\$|\\[A-Za-z]+|\$[^$\s][^$]{0,80}\$/;
  // .sig: a function's signature in the API reference is code (default values such as '$x_3$')
  const skip = "mjx-container, script, style, code, pre, kbd, samp, textarea, .highlight, .MathJax_Preview, .sig";
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  for (let node = walker.nextNode(); node; node = walker.nextNode()) {
    const text = node.nodeValue;
    if (!texPattern.test(text)) continue;
    const parent = node.parentElement;
    if (!parent || parent.closest(skip) || !visible(parent)) continue;
    report.rawTex.push({text: short(text, 120), in: parent.tagName.toLowerCase(), section: where(parent)});
  }
  if (texPattern.test(document.title)) report.rawTex.push({text: document.title, in: "title", section: ""});

  // ---- Saved widget state or widget managers must not reach the page -----------------------
  for (const s of document.querySelectorAll('script[type^="application/vnd.jupyter.widget"]')) {
    report.widgets.push("script " + s.type);
  }
  for (const s of document.querySelectorAll("script[src]")) {
    if (/require(\.min)?\.js|html-manager|jupyter-widgets|embed-amd/.test(s.src)) report.widgets.push("script " + s.src);
  }
  for (const el of document.querySelectorAll(".jupyter-widgets, .widget-area, .jp-OutputArea-output .widget-box")) {
    report.widgets.push("element ." + short(el.className, 60));
  }

  // ---- Links and the ids on this page (resolved by the test) -------------------------------
  const seen = new Set();
  for (const a of document.querySelectorAll("a[href]")) {
    const href = a.href;
    if (seen.has(href)) continue;
    seen.add(href);
    report.links.push({href, text: short(a.textContent, 80)});
  }
  report.ids = [...document.querySelectorAll("[id]")].map((el) => el.id);
  for (const el of document.querySelectorAll("a[name]")) report.ids.push(el.getAttribute("name"));
  return report;
}
