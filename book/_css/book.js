// Behaviour of the rendered book (added to every page by html_js_files in _config.yml).
//
// 1. A comma, colon or full stop after inline math stays on the formula's line. In the HTML a
//    formula is a <span class="math"> and the punctuation the text node after it; the browser
//    may break the line between them, so that a line starts with ",". Each such pair is wrapped
//    in a <span class="fldisc-nobreak"> (white-space: nowrap, book.css). MathJax typesets inside
//    the math span, so the wrapper does not disturb it.
// 2. A number in a table or a printed output never breaks across lines ("3.62e-" / "02":
//    Chromium breaks after the minus of an exponent): in every table cell and every printed
//    output each run of non-space characters that holds a digit is wrapped in a
//    span.fldisc-nobreak, so a line breaks at a space instead.
// 3. An inline formula wider than the room it has (a long tuple on a phone) scrolls sideways in
//    its own box instead of being cut off by the theme: once MathJax has typeset the page, and
//    again whenever the text column changes size, each such span.math gets the class
//    fldisc-wide-math (book.css), and loses it when it fits again.
// 4. Search results show a snippet of each page; Sphinx takes it from the page's text, in which
//    formulas are still TeX source (MathJax typesets them in the browser). The snippet is taken
//    from the page without its formulas and code cells instead.
(function () {
  "use strict";

  function keepPunctuationWithMath(root) {
    for (const span of root.querySelectorAll("span.math")) {
      const next = span.nextSibling;
      if (!next || next.nodeType !== Node.TEXT_NODE) continue;
      const m = /^[,.:;)\]]+/.exec(next.nodeValue);
      if (!m || span.parentElement.classList.contains("fldisc-nobreak")) continue;
      const wrap = document.createElement("span");
      wrap.className = "fldisc-nobreak";
      span.parentNode.insertBefore(wrap, span);
      wrap.appendChild(span);
      wrap.appendChild(document.createTextNode(m[0]));
      next.nodeValue = next.nodeValue.slice(m[0].length);
    }
  }

  function keepNumbersWhole(root) {
    const token = /\S*\d\S*/g;
    for (const cell of root.querySelectorAll("td, th, div.cell_output pre")) {
      const texts = [];
      const walker = document.createTreeWalker(cell, NodeFilter.SHOW_TEXT);
      for (let node = walker.nextNode(); node; node = walker.nextNode()) {
        if (!node.parentElement.closest("span.math, .fldisc-nobreak, mjx-container")) texts.push(node);
      }
      for (const node of texts) {
        const text = node.nodeValue;
        if (!/\d/.test(text)) continue;
        const parts = document.createDocumentFragment();
        let last = 0;
        for (const m of text.matchAll(token)) {
          parts.appendChild(document.createTextNode(text.slice(last, m.index)));
          const span = document.createElement("span");
          span.className = "fldisc-nobreak";
          span.textContent = m[0];
          parts.appendChild(span);
          last = m.index + m[0].length;
        }
        parts.appendChild(document.createTextNode(text.slice(last)));
        node.replaceWith(parts);
      }
    }
  }

  function markWideMath() {
    const spans = [...document.querySelectorAll("span.math")];
    // every width first, then every class: no layout between reads
    const wide = spans.map((span) => {
      const math = span.querySelector("mjx-math");
      return !!math && math.getBoundingClientRect().width > span.clientWidth + 1;
    });
    spans.forEach((span, i) => span.classList.toggle("fldisc-wide-math", wide[i]));
  }

  function scrollWideMath() {
    const typeset = () => {
      if (!(window.MathJax && MathJax.startup && MathJax.startup.promise)) return;
      MathJax.startup.promise.then(() => {
        markWideMath();
        // after every layout that changes the text column's size (a new window width)
        const column = document.querySelector("article.bd-article") || document.body;
        if (typeof ResizeObserver === "function") new ResizeObserver(markWideMath).observe(column);
        else window.addEventListener("resize", () => requestAnimationFrame(markWideMath));
      });
    };
    if (document.readyState === "complete") typeset();
    else window.addEventListener("load", typeset);
  }

  function searchWithoutTex() {
    if (typeof Search === "undefined" || !Search.htmlToText || Search.fldiscPatched) return;
    const original = Search.htmlToText;
    Search.htmlToText = (htmlString, anchor) => {
      const doc = new DOMParser().parseFromString(htmlString, "text/html");
      doc.querySelectorAll("span.math, div.math, .cell_input, .cell_output").forEach((el) => {
        el.replaceWith(doc.createTextNode(" … "));
      });
      return original(doc.documentElement.outerHTML, anchor).replace(/(\s*…\s*)+/g, " … ");
    };
    Search.fldiscPatched = true;
  }

  function start() {
    keepPunctuationWithMath(document);
    keepNumbersWhole(document);
    scrollWideMath();
    searchWithoutTex();
  }

  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", start);
  else start();
})();
