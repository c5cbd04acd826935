"""The generated sign test: a pytest module checking the proof obligations on the compiled code.

Entry point: `test_source(compiled, module_path, test_path)`. It checks, against the generated
module, Lemma 1 (Q > 0 ⇒ φ, Q < 0 ⇒ ¬φ), Corollary 1 where the monitor has only weak or only
strict comparisons and no negation, each scaling function's Def. 4 obligation, sign
preservation of every scaled safety reward against the unscaled Q (after Def. 5), and the reward
identities of Def. 3 and Example 5.

Sampling must hit boundaries, so besides random states it builds *tight* states: for every
atom θ ~ 0 and every variable x that sympy can solve θ = 0 for, rows where x is set to the
solution (the atom is exactly at its boundary, equalities hold), and for every equality, rows
where it holds while a second atom is tight as well.
"""

from __future__ import annotations

import os
from pathlib import Path

import sympy

from . import COMPILER_VERSION, Compiled, ast
from .emit import atoms_of, template_environment
from .terms import rational_exponent, variables

_MAX_TIGHT = 60  # tight-state generators per monitor, to keep the test quick


def to_sympy(term, parameters: dict):
    """A term as a sympy expression; parameters are substituted by their values."""
    if isinstance(term, ast.Num):
        return sympy.nsimplify(term.text) if term.text else sympy.Float(term.value)
    if isinstance(term, ast.Var):
        return sympy.Symbol(term.argument, real=True)
    if isinstance(term, ast.Param):
        return sympy.nsimplify(parameters[term.name])
    if isinstance(term, ast.Neg):
        return -to_sympy(term.operand, parameters)
    if isinstance(term, ast.Call):
        args = [to_sympy(a, parameters) for a in term.args]
        function = {"min": sympy.Min, "max": sympy.Max, "abs": sympy.Abs,
                    "exp": sympy.exp}[term.function]
        return function(*args)
    left, right = to_sympy(term.left, parameters), to_sympy(term.right, parameters)
    if term.op == "^":
        exponent = rational_exponent(term.right)
        if exponent is not None and exponent.denominator % 2 == 1 and exponent.denominator > 1:
            return sympy.real_root(left ** exponent.numerator, exponent.denominator)
        return left ** right
    return {"+": left + right, "-": left - right, "*": left * right, "/": left / right}[term.op]


def _solutions(theta, argument: str, parameters: dict) -> list:
    """Python (numpy) expressions for `argument` that make θ = 0, if sympy finds any quickly."""
    symbol = sympy.Symbol(argument, real=True)
    expression = to_sympy(theta, parameters)
    if expression.has(sympy.Min, sympy.Max, sympy.Abs, sympy.exp):
        return []
    if not expression.is_polynomial(symbol) or sympy.degree(expression, symbol) > 2:
        return []  # solve quadratics at most: quick, and real roots in closed form
    try:
        roots = sympy.solve(sympy.Eq(expression, 0), symbol)
    except (NotImplementedError, ValueError, TypeError):
        return []
    printer = sympy.printing.numpy.NumPyPrinter({"fully_qualified_modules": True})
    return [printer.doprint(root) for root in roots if root.is_real is not False][:2]


def _tight_generators(cm, parameters: dict) -> list:
    """(description, [(argument, expression), ...]) rows to overwrite for boundary states."""
    atoms = {a.atom_id: a for a in atoms_of(cm.normal)}
    singles = []
    for atom in atoms.values():
        for argument in dict.fromkeys(v.argument for v in variables(atom.theta)):
            for solution in _solutions(atom.theta, argument, parameters):
                singles.append((atom, argument, solution))
    generators = [(f"atom {a.atom_id} tight in {x}", [(x, s)]) for a, x, s in singles]
    for equality, x, sx in singles:
        if equality.op != "=":
            continue
        for other, y, sy in singles:
            if other.atom_id != equality.atom_id and y != x:
                generators.append((f"atom {equality.atom_id} holds, atom {other.atom_id} "
                                   f"tight in {y}", [(x, sx), (y, sy)]))
    return generators[:_MAX_TIGHT]


def _corollary(normal) -> str:
    """"weak", "strict" or "" (Corollary 1 needs ∧/∨ only and one kind of comparison)."""
    kinds = set()

    def walk(node):
        if isinstance(node, ast.Atom):
            kinds.add("weak" if node.op in (">=", "=") else "strict")
            return True
        if isinstance(node, (ast.And, ast.Or)):
            return all([walk(p) for p in node.parts])
        return isinstance(node, ast.Truth)

    return kinds.pop() if walk(normal) and len(kinds) == 1 else ""


def _boundaries(function: ast.ScalingFunction, parameters: dict) -> list:
    """Constants the case conditions compare r against (where the cases switch)."""
    found = set()

    def walk(node):
        if isinstance(node, ast.Compare):
            for side in (node.left, node.right):
                if not any(True for _ in variables(side)):
                    try:
                        found.add(float(to_sympy(side, parameters)))
                    except (TypeError, ValueError):
                        pass
        elif isinstance(node, (ast.And, ast.Or)):
            for part in node.parts:
                walk(part)
        elif isinstance(node, ast.Not):
            walk(node.operand)
        elif isinstance(node, (ast.Implies, ast.Iff)):
            walk(node.left)
            walk(node.right)

    for piece in function.pieces:
        if piece.condition is not None:
            walk(piece.condition)
    return sorted(found)


def test_source(compiled: Compiled, module_path, test_path) -> str:
    """The sign test's source; it imports the module at `module_path` relative to itself."""
    model = compiled.model
    relative = os.path.relpath(Path(module_path).resolve(), Path(test_path).resolve().parent)
    monitors = [dict(name=name, arguments=cm.monitor.arguments, corollary=_corollary(cm.normal),
                     tight=_tight_generators(cm, model.parameters))
                for name, cm in compiled.monitors.items()]
    scalings = [dict(name=name, boundaries=_boundaries(f, model.parameters))
                for name, f in model.scalings.items()]
    safeties = [dict(name=name, monitor=s.monitor, function=name)
                for name, s in compiled.safeties.items()]
    rewards = [dict(name=name, kind=r.kind, monitor=r.monitor, delta=r.delta, gamma=r.gamma)
               for name, r in compiled.rewards.items()]
    safeties += [dict(name=f"R_S of {r['name']}", monitor=r["monitor"],
                      function=r["name"] + ("_robustness" if r["kind"] == "logical_constraint"
                                            else "_potential"))
                 for r in rewards]
    return template_environment().get_template("signtest.py.j2").render(
        version=COMPILER_VERSION, source_name=compiled.source_name,
        sha256=compiled.source_sha256, module_path=Path(relative).as_posix(),
        monitors=monitors, scalings=scalings, safeties=safeties, rewards=rewards)
