"""Long formulas broken over aligned lines so that they fit the text column."""

from __future__ import annotations

import sympy as sp


# Long formulas for the text column
# ==============================================================================================

def _latex_width(tex: str) -> float:
    """A rough rendered width of a LaTeX string, in characters: fractions count their wider part,
    sub- and superscripts 0.7, a command one character (\\operatorname{…} and \\text{…} their
    text); enough to decide where a long sum must break."""
    pos = 0

    def group() -> float:  # the width of {…} or of one token at pos
        nonlocal pos
        if pos < len(tex) and tex[pos] == "{":
            pos += 1
            w = seq("}")
            pos += 1
            return w
        return token()

    def token() -> float:
        nonlocal pos
        if pos >= len(tex):
            return 0.0
        c = tex[pos]
        if c == "\\":
            j = pos + 1
            while j < len(tex) and tex[j].isalpha():
                j += 1
            name = tex[pos + 1:j] or tex[pos + 1:pos + 2]
            pos = max(j, pos + 2) if name and not name[0].isalpha() else j
            if name == "frac":
                return max(group(), group())
            if name in ("operatorname", "text", "mathrm", "mathbf"):
                return group()
            if name == "sqrt":
                return group() + 1.0
            if name in ("left", "right", "bigl", "bigr", "Bigl", "Bigr", "big", "Big"):
                return token()
            if name in (",", ";", "!", " ", "quad"):
                return 0.3
            return 1.0
        pos += 1
        if c in "^_":
            return 0.7 * group()
        if c in " {}":
            return 0.0
        if c in "+-=<>":  # a binary operator or relation, with its spaces
            return 1.8
        return 1.0

    def seq(stop: str | None = None) -> float:
        nonlocal pos
        w = 0.0
        while pos < len(tex) and (stop is None or tex[pos] != stop):
            w += group() if tex[pos] == "{" else token()
        return w

    return seq()


def math_lines(lhs: str, expr, width: float = 48, order: str | None = None, aligned: bool = True) -> str:
    """``lhs = expr`` as LaTeX, with a long sum broken into ``aligned`` lines.

    Parameters
    ----------
    lhs : str
        The LaTeX of the left-hand side; ``""`` for the right-hand side alone (e.g. inline in a
        table or list, where the lines are then aligned on their left).
    expr : sympy expression
        The right-hand side; if it is a sum whose LaTeX is wider than ``width`` characters (as
        :func:`_latex_width` estimates them), its terms are distributed over several lines,
        each continued with its sign.
    width : float
        The widest line, in characters (about 55 fit the book's column at 1280 px; the default
        leaves room for an equation number).
    order : str, optional
        The term order, passed to sympy's LaTeX printer (e.g. ``"rev-lex"``).
    aligned : bool
        False: return the rows only (``lhs &= …`` and its continuation rows), to be joined with
        the rows of other formulas by ``\\\\`` inside one ``aligned`` environment.

    Returns
    -------
    str
        LaTeX for ``IPython.display.Math`` or ``$…$``: ``lhs = …`` on one line when it fits,
        else an ``aligned`` environment (or its rows, with ``aligned=False``).

    Examples
    --------
    >>> import sympy as sp
    >>> x = sp.Symbol("x")
    >>> math_lines("y", x + 1)
    'y = x + 1'
    >>> print(math_lines("y", sum(x**k for k in range(12)), width=20))
    \\begin{aligned}y &= x^{11} + x^{10} + x^{9} + x^{8} + x^{7} \\\\ &\\quad + x^{6} + x^{5} + x^{4} + x^{3} + x^{2} \\\\ &\\quad + x + 1\\end{aligned}
    """
    expr = sp.sympify(expr)
    whole = sp.latex(expr, order=order)
    first = f"{lhs} &= " if lhs else "&"
    if not isinstance(expr, sp.Add) or _latex_width(lhs + whole) <= width:
        if not aligned:
            return first + whole
        return f"{lhs} = {whole}" if lhs else whole
    lines: list[str] = []
    line, used = "", _latex_width(lhs) + 1
    for k, term in enumerate(expr.as_ordered_terms(order=order)):
        tex = sp.latex(term, order=order)
        sign, body = ("-", tex[1:].lstrip()) if tex.startswith("-") else ("+", tex)
        piece = (f"- {body}" if sign == "-" else body) if k == 0 else f" {sign} {body}"
        w = _latex_width(piece)
        if line and used + w > width:
            lines.append(line)
            line, used = f"{sign} {body}", 2 + w
        else:
            line, used = line + piece, used + w
    lines.append(line)
    rows = first + " \\\\ &\\quad ".join(lines)
    return "\\begin{aligned}" + rows + "\\end{aligned}" if aligned else rows


# ==============================================================================================
