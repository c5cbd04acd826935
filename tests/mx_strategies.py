"""Hypothesis strategies that write `.mx` files: from the grammar, then mutated.

`sources()` draws a whole file: declarations in a plausible order (parameters, state, some
definitions, monitors, scaling functions, safety rewards, rewards), with names drawn from the
ones most likely to break a code generator (Python keywords and builtins, the emitter's own
names, KeYmaera X's `xpost`, `xpost()`, `xpost_0`, `A()`), numbers from the edges of float64,
deep and wide terms; `mutated()` then edits characters (deletes, duplicates, inserts control
characters, quotes, surrogates), so that the parser's error paths are exercised as much as the
compiler's.
"""

from __future__ import annotations

import keyword

from hypothesis import strategies as st

NAMES = [
    "x",
    "y",
    "v",
    "a",
    "t0",
    "s0",
    "out",
    "np",
    "min",
    "range",
    "float",
    "lambda",
    "in",
    "None",
    "True",
    "def",
    "if",
    "with",
    "columns",
    "size",
    "goal_reward",
    "reward",
    "x_",
    "x_0",
    "r",
    "i",
    "c",
    "q",
    "math",
    "exp",
    "abs",
    "trueSpeed",
    "import",
    "do",
]
PARAMS = ["A", "B", "eps", "class", "pass", "inf", "nan", "e1", "tau"]
NUMBERS = [
    "0",
    "1",
    "2",
    "3",
    "0.1",
    "1.5",
    "10",
    "1e-3",
    "2.5e2",
    "1e300",
    "1e-300",
    "7",
    "0.0",
    "123456789012345678901234567890",
    "5e-324",
    "1e308",
    "4",
]
OPS = ["+", "-", "*", "/", "^"]
COMPARISONS = ["<", "<=", ">", ">=", "=", "!=", "≤", "≥", "≠"]
CONNECTIVES = ["&", "|", "->", "<->", "<-", "∧", "∨", "→"]


def _name(variables):
    return st.sampled_from(variables)


def terms(variables, parameters, depth=3):
    leaf = st.one_of(
        st.sampled_from(NUMBERS),
        st.sampled_from(variables),
        st.sampled_from([v + "post" for v in variables] + [v + "+" for v in variables]),
        st.sampled_from([p + "()" for p in parameters] + list(parameters) + ["K()", "zz()"]),
        st.sampled_from([v + "post()" for v in variables] + [v + "post_0" for v in variables]),
    )
    if depth == 0:
        return leaf
    smaller = terms(variables, parameters, depth - 1)
    return st.one_of(
        leaf,
        st.tuples(smaller, st.sampled_from(OPS), smaller).map(lambda t: f"{t[0]} {t[1]} {t[2]}"),
        smaller.map(lambda t: f"-{t}" if not t.startswith("-") else f"-({t})"),
        smaller.map(lambda t: f"({t})"),
        st.tuples(st.sampled_from(["min", "max"]), st.lists(smaller, min_size=1, max_size=4)).map(
            lambda t: f"{t[0]}({', '.join(t[1])})"
        ),
        st.tuples(st.sampled_from(["abs", "exp"]), smaller).map(lambda t: f"{t[0]}({t[1]})"),
        st.tuples(
            smaller,
            st.sampled_from(["2", "3", "(1/3)", "(2/3)", "-1", "0", "1e20", "0.5", "(-1/3)"]),
        ).map(lambda t: f"({t[0]})^{t[1]}"),
    )


def formulas(variables, parameters, depth=3):
    term = terms(variables, parameters, 2)
    atom = st.one_of(
        st.tuples(term, st.sampled_from(COMPARISONS), term).map(lambda t: f"{t[0]} {t[1]} {t[2]}"),
        st.sampled_from(["true", "false"]),
    )
    if depth == 0:
        return atom
    smaller = formulas(variables, parameters, depth - 1)
    return st.one_of(
        atom,
        st.tuples(smaller, st.sampled_from(CONNECTIVES), smaller).map(
            lambda t: f"({t[0]}) {t[1]} ({t[2]})"
        ),
        st.lists(smaller, min_size=2, max_size=6).map(lambda parts: " & ".join(parts)),
        st.lists(smaller, min_size=2, max_size=6).map(lambda parts: " | ".join(parts)),
        smaller.map(lambda f: f"!({f})"),
        st.tuples(smaller, st.integers(1, 40)).map(lambda t: "(" * t[1] + t[0] + ")" * t[1]),
    )


def scaling(name: str, parameters):
    variable = st.sampled_from(["r", "s", "lambda", "x"])

    def pieces(v):
        value = terms([v], parameters, 2)
        condition = formulas([v], parameters, 1)
        return st.tuples(st.lists(st.tuples(value, condition), max_size=2), value).map(
            lambda t: ", ".join([f"{a} if {b}" for a, b in t[0]] + [f"{t[1]} otherwise"])
        )

    return variable.flatmap(lambda v: pieces(v).map(lambda body: f"scaling {name}({v}) = {body};"))


@st.composite
def sources(draw):
    variables = draw(st.lists(st.sampled_from(NAMES), min_size=0, max_size=6, unique=True))
    parameters = draw(st.lists(st.sampled_from(PARAMS), max_size=3, unique=True))
    parameters = [p for p in parameters if p not in variables]
    lines = []
    if draw(st.booleans()):
        lines.append('import "scalings.mx";')
    for p in parameters:
        lines.append(f"param {p} = {draw(st.sampled_from(NUMBERS + ['(-2)^3', '1/0', 'A']))};")
    if variables:
        lines.append(f"state {', '.join(variables)};")
    if draw(st.booleans()):
        lines.append(f"tolerance {draw(st.sampled_from(['0', '1e-9', '0.5', '-1']))};")
    used_vars = variables or ["x"]
    if draw(st.booleans()):
        lines.append(f"def S = {draw(terms(used_vars, parameters, 2))};")
    monitors = draw(
        st.lists(
            st.sampled_from(["m", "lambda", "slc", "MONITORS", "m_robustness"]),
            min_size=0,
            max_size=2,
            unique=True,
        )
    )
    for monitor in monitors:
        lines.append(f"monitor {monitor} = {draw(formulas(used_vars, parameters))};")
    if draw(st.booleans()):
        lines.append(draw(scaling(draw(st.sampled_from(["C", "None", "m_verdict"])), parameters)))
    target = monitors[0] if monitors else "m"
    for kind in draw(st.lists(st.sampled_from(["lcr", "pbrs", "safety"]), max_size=3)):
        name = draw(st.sampled_from(["R", "P", "float", "goal", "SOURCE", "class"]))
        if kind == "lcr":
            delta = draw(st.sampled_from(["", ", delta = 1", ", delta = 0", ", delta = -2"]))
            lines.append(f"reward {name} = logical_constraint(Q({target}){delta});")
        elif kind == "pbrs":
            gamma = draw(
                st.sampled_from(
                    ["", ", gamma = 1", ", gamma = 0", ", gamma = 0.99", ", gamma = 1.5"]
                )
            )
            lines.append(f"reward {name} = potential_shaping(Q({target}){gamma});")
        else:
            rule = draw(st.sampled_from(["", " with C on {x}", " with strong_penalty on (x)"]))
            lines.append(f"safety {name} = Q({target}){rule};")
    separator = draw(st.sampled_from(["\n", " ", "\n\n", "\r\n", "\n// c\n", "\f"]))
    return separator.join(lines) + "\n"


_EDIT_CHARACTERS = [
    "(",
    ")",
    ";",
    "&",
    "|",
    "!",
    "-",
    "+",
    "^",
    "=",
    "<",
    ">",
    "x",
    "1",
    "e",
    "\n",
    "\f",
    "\v",
    "\x00",
    '"',
    "'",
    "\\",
    "\u2028",
    "\ud800",
    "é",
    "∞",
    "true",
    "post",
    "()",
    "_0",
    "/*",
    "*/",
    "//",
]


@st.composite
def mutated(draw):
    text = draw(sources())
    for _ in range(draw(st.integers(0, 4))):
        if not text:
            break
        position = draw(st.integers(0, len(text) - 1))
        edit = draw(st.sampled_from(["delete", "insert", "duplicate", "replace"]))
        if edit == "delete":
            text = text[:position] + text[position + 1 :]
        elif edit == "insert":
            text = text[:position] + draw(st.sampled_from(_EDIT_CHARACTERS)) + text[position:]
        elif edit == "duplicate":
            end = min(len(text), position + draw(st.integers(1, 20)))
            text = text[:end] + text[position:end] + text[end:]
        else:
            text = text[:position] + draw(st.sampled_from(_EDIT_CHARACTERS)) + text[position + 1 :]
    return text


FILE_NAMES = st.one_of(
    st.just("fuzz.mx"),
    st.text(
        alphabet=st.characters(codec="utf-8", exclude_categories=["Cs"]), min_size=1, max_size=12
    ).map(lambda t: t.replace("/", "_") + ".mx"),
    st.sampled_from(
        [
            'evil\nopen("PWNED", "w")\n#.mx',
            'd"""+open("PWNED","w").name+"""x.mx',
            "a\\'b.mx",
            "\u2028.mx",
        ]
    ),
)

assert "lambda" in keyword.kwlist  # the names above are meant to include reserved words
