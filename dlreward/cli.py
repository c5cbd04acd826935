"""The `dlreward` command line.

    dlreward compile FILE.mx -o OUT.py [--test OUT_TEST.py] [--param NAME=VALUE ...]
    dlreward show FILE.mx [--stage parsed|normalised|q|scaled|reward]
    dlreward eval FILE.mx --at v=13 p=100 ... [--goal-reward R]
    dlreward check [--models models] [--generated generated] [--update]
    dlreward train | evaluate | report | sweep ...   (the experiment harness)

Exit status: 0 on success, 1 on a user error (its message on stderr), 2 on a usage error.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .compiler.errors import MxError

STAGES = ("parsed", "normalised", "q", "scaled", "reward")


def _assignments(pairs, option: str) -> dict:
    values = {}
    for pair in pairs or ():
        name, sep, text = pair.partition("=")
        try:
            if not sep:
                raise ValueError
            values[name.strip()] = float(text)
        except ValueError:
            raise MxError(f"{option}: expected NAME=NUMBER, got {pair!r}") from None
    return values


# ---------------------------------------------------------------- compile


def cmd_compile(args) -> int:
    from .build import compile_to_files

    compiled = compile_to_files(Path(args.file), Path(args.output),
                                Path(args.test) if args.test else None,
                                _assignments(args.param, "--param"))
    for obligation in compiled.obligations.values():
        print(f"scaling {obligation.scaling}: Def. 4 {obligation.status} ({obligation.detail})")
    print(f"wrote {args.output}" + (f" and {args.test}" if args.test else ""))
    return 0


# ------------------------------------------------------------------- show


def cmd_show(args) -> int:
    from .compiler import compile_file
    from .compiler.printing import show, show_wrapped

    compiled = compile_file(args.file, _assignments(args.param, "--param"))
    stage = args.stage
    for name, cm in compiled.monitors.items():
        if stage == "parsed":
            print(f"monitor {name}({', '.join(cm.monitor.arguments)}):")
            print(show_wrapped(cm.monitor.formula, indent="    "))
            for atom_id, text in enumerate(cm.monitor.atoms):
                print(f"    atom {atom_id}: {text}")
        elif stage == "normalised":
            print(f"monitor {name}, normalised (Def. 2's atoms, equalities first):")
            for part in _disjuncts(cm.normal):
                print("    " + show(part))
        elif stage == "q":
            print(f"Q({name}) =")
            print(show_wrapped(cm.robustness, indent="    "))
    if stage == "scaled":
        for name, safety in compiled.safeties.items():
            print(f"safety {name} =")
            print(show_wrapped(safety.tree, indent="    "))
        for name, reward in compiled.rewards.items():
            print(f"R_S of reward {name} =")
            print(show_wrapped(reward.safety, indent="    "))
        for name, obligation in compiled.obligations.items():
            print(f"scaling {name}: Def. 4 {obligation.status} ({obligation.detail})")
    if stage == "reward":
        for name, reward in compiled.rewards.items():
            print(f"reward {name} ({reward.kind}): {reward.formula}")
            print("    R_S =")
            print(show_wrapped(reward.safety, indent="        "))
    return 0


def _disjuncts(formula):
    from .compiler import ast

    return formula.parts if isinstance(formula, ast.Or) else (formula,)


# ------------------------------------------------------------------- eval


def cmd_eval(args) -> int:
    from .build import load

    module = load(args.file, _assignments(args.param, "--param"))
    state = _assignments(args.at, "--at")
    for name, info in module.MONITORS.items():
        missing = [a for a in info["arguments"] if a not in state]
        if missing:
            raise MxError(f"--at is missing {', '.join(missing)} for monitor {name} "
                          f"(arguments: {', '.join(info['arguments'])})")
        values = [state[a] for a in info["arguments"]]
        atom = getattr(module, f"{name}_deciding_atom")(*values)
        print(f"{name}: verdict {getattr(module, f'{name}_verdict')(*values)}, "
              f"Q = {getattr(module, f'{name}_robustness')(*values):.6g}, deciding atom "
              f"{atom}: {info['atoms'][atom] if atom >= 0 else 'true/false'}")
    for name in module.SAFETY_REWARDS:
        monitor = module.MONITORS[module.SAFETY_REWARDS[name]]
        values = [state[a] for a in monitor["arguments"]]
        print(f"safety {name} = {getattr(module, name)(*values):.6g}")
    for name, info in module.REWARDS.items():
        values = [state[a] for a in module.MONITORS[info["monitor"]]["arguments"]]
        if info["kind"] == "logical_constraint":
            value = getattr(module, name)(*values, args.goal_reward)
            print(f"reward {name} (R_G = {args.goal_reward:g}) = {value:.6g}")
        else:
            potential = getattr(module, f"{name}_potential")(*values)
            value = getattr(module, name)(*values, args.goal_reward, args.previous_potential)
            print(f"reward {name} (R = {args.goal_reward:g}, previous Φ = "
                  f"{args.previous_potential:g}): Φ = {potential:.6g}, R' = {value:.6g}")
    return 0


# ------------------------------------------------------------------ check


def cmd_check(args) -> int:
    from .build import write_atomically
    from .compiler import compile_file
    from .compiler.emit import module_source
    from .compiler.signtest import test_source

    models = sorted(Path(args.models).glob("*.mx"))
    if not models:
        raise MxError(f"no .mx files in {args.models}")
    generated = Path(args.generated)
    stale = []
    for model in models:
        compiled = compile_file(model)
        module_path = generated / f"{model.stem}_reward.py"
        test_path = generated / f"test_{model.stem}_reward.py"
        expected = {module_path: module_source(compiled),
                    test_path: test_source(compiled, module_path, test_path)}
        for path, text in expected.items():
            current = path.read_text(encoding="utf-8") if path.is_file() else None
            if current != text:
                stale.append(path)
                if args.update:
                    write_atomically(path, text)
    if stale and not args.update:
        for path in stale:
            print(f"out of date: {path}", file=sys.stderr)
        print("run `dlreward check --update` and commit generated/", file=sys.stderr)
        return 1
    verb = "updated" if stale else "up to date"
    print(f"{len(models)} model(s), generated/ {verb}"
          + (": " + ", ".join(str(p) for p in stale) if stale else ""))
    return 0


# ----------------------------------------------------------------- parser


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dlreward", description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)

    p = commands.add_parser("compile", help="compile an .mx file to a reward module")
    p.add_argument("file")
    p.add_argument("-o", "--output", required=True, help="the generated module (.py)")
    p.add_argument("--test", help="also write the generated sign test (.py)")
    p.add_argument("--param", nargs="*", metavar="NAME=VALUE", help="override parameters")
    p.set_defaults(handler=cmd_compile)

    p = commands.add_parser("show", help="print a compiler stage as readable math")
    p.add_argument("file")
    p.add_argument("--stage", choices=STAGES, default="q")
    p.add_argument("--param", nargs="*", metavar="NAME=VALUE")
    p.set_defaults(handler=cmd_show)

    p = commands.add_parser("eval", help="evaluate monitors and rewards at one state")
    p.add_argument("file")
    p.add_argument("--at", nargs="+", required=True, metavar="NAME=VALUE")
    p.add_argument("--goal-reward", type=float, default=0.0,
                   help="R_G for logical constraint rewards, R for potential shaping")
    p.add_argument("--previous-potential", type=float, default=0.0)
    p.add_argument("--param", nargs="*", metavar="NAME=VALUE")
    p.set_defaults(handler=cmd_eval)

    p = commands.add_parser("check", help="fail if generated/ differs from a recompile")
    p.add_argument("--models", default="models")
    p.add_argument("--generated", default="generated")
    p.add_argument("--update", action="store_true", help="rewrite the stale files")
    p.set_defaults(handler=cmd_check)

    _add_experiment_commands(commands)
    return parser


def _add_experiment_commands(commands) -> None:
    try:
        from .experiments.commands import add_parsers
    except ModuleNotFoundError as missing:
        inside_harness = (missing.name or "").startswith("dlreward.") and missing.name not in (
            "dlreward.experiments", "dlreward.experiments.commands")
        if inside_harness:
            raise
        return  # a compiler-only checkout, or the `train` extra is not installed

    add_parsers(commands)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except MxError as error:
        print(error, file=sys.stderr)
        return 1
    except ValueError as error:  # raised by generated code for NaN/infinite inputs
        print(f"error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
