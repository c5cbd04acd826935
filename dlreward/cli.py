"""The `dlreward` command line.

    dlreward compile FILE.mx -o OUT.py [--test OUT_TEST.py] [--param NAME=VALUE ...]
    dlreward show FILE.mx [--stage parsed|normalised|q|scaled|reward]
    dlreward eval FILE.mx --at v=13 p=100 ... [--goal-reward R]
    dlreward plot FILE.mx --x v --y e-p --at p=0 vdes=13.89 ... [--reward LCR] [-o slc.png]
    dlreward check [--models models] [--generated generated] [--update]
    dlreward train | evaluate | report | sweep ...   (the experiment harness)

Exit status: 0 on success, 1 on a user error (its message on stderr), 2 on a usage error, 3 on
an internal error of the compiler (a bug in dlreward: the generated module failed its own check).
"""

from __future__ import annotations

import argparse
import difflib
import logging
import os
import sys
import threading
import time
from pathlib import Path

from . import __version__
from .compiler import compile_file, read_source
from .compiler.backends import targets
from .compiler.errors import CompilerBug, MxError
from .compiler.language import ast
from .compiler.language.show import show, show_wrapped
from .compiler.language.traversal import state_arguments, walk
from .compiler.passes.rewards import scalings_used
from .compiler.reward_kinds import REGISTERED as REWARD_KINDS
from .compiler.reward_kinds import reward_kind

# A command imports what it needs beyond the compiler's passes when it runs: the emitters
# (jinja2), the build, the KeYmaera X front end, the experiment harness (torch or jax), so that
# `dlreward --help` or a usage error loads none of them.

STAGES = ("parsed", "normalised", "q", "scaled", "reward")


def assignment(text: str) -> tuple:
    """`NAME=NUMBER` for --at and --param (argparse reports anything else as a usage error);
    a post-state `x+=1` is `xpost`, its argument name."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if name.endswith("+") and name[:-1].strip():
        name = name[:-1].strip() + "post"
    if not sep or not name:
        raise argparse.ArgumentTypeError(
            f"expected NAME=VALUE, got {text!r} (the .mx file comes before the options)"
        )
    try:
        return name, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: {value!r} is not a number") from None


def _assignments(pairs, option: str = "--param") -> dict:
    """NAME=VALUE pairs as a dict; a name given twice is an error, not the last one winning."""
    values: dict[str, float] = {}
    for name, value in pairs or ():
        if name in values and values[name] != value:
            raise MxError(
                f"{option} gives {name} twice ({values[name]:g} and {value:g}); give each name once"
            )
        values[name] = value
    return values


def _did_you_mean(name: str, known) -> str:
    close = difflib.get_close_matches(name, sorted(known), n=1)
    return f" (did you mean {close[0]}?)" if close else ""


# ---------------------------------------------------------------- compile


def cmd_compile(args) -> int:
    from .build import compile_to_files
    from .compiler.checks.signtest import SUPPORT_NAME

    summary: list = []
    with _ProgressOnStderr("dlreward"):
        compiled = compile_to_files(
            Path(args.file),
            Path(args.output),
            Path(args.test) if args.test else None,
            _assignments(args.param),
            summary,
            args.target,
            _kyx_options(args),
        )
    _warn_about(compiled, args.file)
    if args.quiet:
        return 0
    for line in summary:
        print(line)
    for name in _reported_scalings(compiled):
        obligation = compiled.obligations[name]
        print(f"scaling {obligation.scaling}: Def. 4 {obligation.status} ({obligation.detail})")
    support = Path(args.test).parent / SUPPORT_NAME if args.test else None
    print(
        f"wrote {args.output}"
        + (f" and {args.test}, which imports its checks from {support}" if args.test else "")
    )
    return 0


def _reported_scalings(compiled) -> list:
    """The scaling functions whose Def. 4 proof a compile reports: those a safety reward or
    reward applies, and those the compiled file declares itself. An imported library's others
    (`import "scalings.mx";` brings three) are proved too, and every one that fails is an error
    either way, but a line for each would bury the ones that matter."""
    used = {
        s
        for tree in [
            *(f.tree for f in compiled.safeties.values()),
            *(r.safety for r in compiled.rewards.values()),
        ]
        for s in scalings_used(tree)
    }
    model = compiled.model
    return [
        name
        for name, function in model.scalings.items()
        if name in compiled.obligations
        and (name in used or function.span is None or function.span.file == model.file)
    ]


class _ProgressOnStderr(logging.Handler):
    """Shows what a long compile is doing: the latest INFO message under `logger`, on
    stderr, once the command has run `after` seconds, then a line at most every `every`
    seconds (on a terminal, one line rewritten in place at most every second). A quick
    compile prints nothing; a slow one is never silent for minutes. A watcher thread prints,
    so a stage that takes long without a new message still shows (with the seconds so far)."""

    def __init__(self, logger: str, after: float = 2.0, every: float = 5.0):
        super().__init__(logging.INFO)
        self.logger = logging.getLogger(logger)  # its children's records propagate to it
        self.after, self.every = after, every
        self.terminal = sys.stderr.isatty()
        self.latest, self.shown, self.last = None, False, 0.0
        self.done = threading.Event()

    def __enter__(self):
        self.start = time.monotonic()
        self.level_before = self.logger.level
        self.logger.addHandler(self)
        self.logger.setLevel(logging.INFO)
        self.watcher = threading.Thread(target=self._watch, daemon=True)
        self.watcher.start()
        return self

    def __exit__(self, *exc):
        self.done.set()
        self.watcher.join()
        self.logger.removeHandler(self)
        self.logger.setLevel(self.level_before)
        if self.shown and self.terminal:
            print(file=sys.stderr)

    def emit(self, record):
        self.latest = record.getMessage()

    def _watch(self):
        while not self.done.wait(0.5):
            now = time.monotonic()
            if self.latest is None or now - self.start < self.after:
                continue
            if self.shown and now - self.last < (1.0 if self.terminal else self.every):
                continue
            self.last, self.shown = now, True
            line = f"{self.latest} ({now - self.start:.0f} s)"
            if self.terminal:
                print("\r" + line + "\033[K", end="", file=sys.stderr, flush=True)
            else:
                print(line, file=sys.stderr, flush=True)


def _constant_atoms(compiled) -> list:
    """(monitor, atom text) of every atom that reads no state variable (`0 <= ep`): its truth
    is the same in every state (as a conjunct it is guarded, not a cap on Q: docs/semantics.md,
    "Conjuncts over constants")."""
    found = []
    for name, cm in compiled.monitors.items():
        for node in walk(cm.normal, leaves=ast.TERM_TYPES):
            if isinstance(node, ast.Atom) and not state_arguments(node.theta):
                found.append((name, cm.monitor.atoms[node.atom_id]))
    return sorted(set(found))


def _constant_monitor_warning(name: str, formula, filename) -> None:
    """A monitor that is `true` or `false` decides nothing about a transition: `false` is a
    model whose controller can never act (its tests contradict each other or the constant
    assumptions), `true` one that constrains no variable; its sign test tests nothing."""
    if not isinstance(formula, ast.Truth):
        return
    meaning = (
        (
            "no transition satisfies it: the model's controller can never act (its tests "
            "contradict each other or the model's assumptions on its constants), and every "
            "reward built on it is the same penalty in every state"
        )
        if not formula.value
        else (
            "every transition satisfies it: it constrains nothing, and every reward built "
            "on it is the same in every state"
        )
    )
    print(
        f"warning: {filename}: monitor {name} is {'true' if formula.value else 'false'}: "
        f"{meaning}; its sign test has nothing to test",
        file=sys.stderr,
    )


def _synthesis_notes(syntheses: dict, filename) -> None:
    """How a KeYmaera X problem was read, where the user should know (`Synthesis.notes`)."""
    for synthesis in syntheses.values():
        for note in getattr(synthesis, "notes", ()):
            print(f"note: {filename}: {note}", file=sys.stderr)


def _warn_about(compiled, filename) -> None:
    """Things that compile but that a user most likely did not mean."""
    _synthesis_notes(compiled.controllers, filename)
    for name, cm in compiled.monitors.items():
        _constant_monitor_warning(name, cm.monitor.formula, filename)
    for monitor, atom in _constant_atoms(compiled):
        print(
            f"warning: {filename}: atom '{atom}' of monitor {monitor} reads no state "
            "variable: it holds in every state or in none (an assumption on constants "
            "belongs to the model, not the monitor); as a conjunct it guards Q instead of "
            'capping it (docs/semantics.md, "Conjuncts over constants")',
            file=sys.stderr,
        )
    if not compiled.monitors:
        print(
            f"warning: {filename} declares no monitor: the module has no monitor or reward "
            "functions",
            file=sys.stderr,
        )
    constants = sorted({c for cm in compiled.monitors.values() for c in cm.monitor.constants})
    if constants:
        hints = [
            f"did you mean {close[0]}()?"
            for c in constants
            for close in [difflib.get_close_matches(c, compiled.model.parameters, n=1)]
            if close
        ]
        one = len(constants) == 1
        print(
            f"note: {', '.join(c + '()' for c in constants)} "
            f"{'has' if one else 'have'} no 'param' declaration: "
            f"{'it is an argument' if one else 'they are arguments'} of the generated "
            "functions" + (" (" + "; ".join(hints) + ")" if hints else ""),
            file=sys.stderr,
        )


# ------------------------------------------------------------------- show


def cmd_show(args) -> int:
    from . import kyx  # noqa: F401  (registers the front end of .kyx and .key files)

    compiled = compile_file(args.file, _assignments(args.param))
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
    empty = {
        "parsed": not compiled.monitors,
        "normalised": not compiled.monitors,
        "q": not compiled.monitors,
        "scaled": not (compiled.safeties or compiled.rewards or compiled.obligations),
        "reward": not compiled.rewards,
    }[stage]
    if empty:
        what = {"scaled": "no safety reward, reward or scaling", "reward": "no reward"}.get(
            stage, "no monitor"
        )
        print(f"{args.file} declares {what}: stage {stage} has nothing to show")
        return 0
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
    return formula.parts if isinstance(formula, ast.Or) else (formula,)


# ------------------------------------------------------------------- eval


def cmd_eval(args) -> int:
    from .build import load

    module = load(args.file, _assignments(args.param))
    state = _assignments(args.at, "--at")
    # a whole state may be given: every state variable and post-state, read or not
    arguments = sorted({a for info in module.MONITORS.values() for a in info["arguments"]})
    known = set(arguments) | set(module.STATE) | {x + "post" for x in module.STATE}
    unknown = sorted(set(state) - known)
    if unknown:
        raise MxError(
            f"--at names no state variable or argument of the monitors: "
            f"{', '.join(n + _did_you_mean(n, known) for n in unknown)} "
            f"(state: {', '.join(module.STATE) or 'none'}; arguments: "
            f"{', '.join(arguments) or 'none'})"
        )
    if not module.MONITORS:
        print(f"{args.file} declares no monitor")
    for name, info in module.MONITORS.items():
        missing = [a for a in info["arguments"] if a not in state]
        if missing:
            raise MxError(
                f"--at is missing {', '.join(missing)} for monitor {name} "
                f"(arguments: {', '.join(info['arguments'])})"
            )
        values = [state[a] for a in info["arguments"]]
        functions = {role: getattr(module, f) for role, f in info["functions"].items()}
        atom = functions["deciding_atom"](*values)
        print(
            f"{name}: verdict {functions['verdict'](*values)}, "
            f"Q = {functions['robustness'](*values):.6g}, deciding atom "
            f"{atom}: {info['atoms'][atom] if atom >= 0 else 'true/false'}"
        )
    for name, monitor_name in module.SAFETY_REWARDS.items():
        monitor = module.MONITORS[monitor_name]
        values = [state[a] for a in monitor["arguments"]]
        function = getattr(module, module.PYTHON_NAMES[name])
        print(f"safety {name} = {function(*values):.6g}")
    for name, info in module.REWARDS.items():
        values = [state[a] for a in module.MONITORS[info["monitor"]]["arguments"]]
        functions = {role: getattr(module, f) for role, f in info["functions"].items()}
        kind = reward_kind(info["kind"])
        base = f"{kind.base_symbol} = {args.goal_reward:g}"
        if kind.previous is None:
            value = functions["reward"](*values, args.goal_reward)
            print(f"reward {name} ({base}) = {value:.6g}")
        else:
            current = functions[kind.safety_role](*values)
            value = functions["reward"](*values, args.goal_reward, args.previous_potential)
            symbol = kind.current_symbol
            print(
                f"reward {name} ({base}, previous {symbol} = {args.previous_potential:g}): "
                f"{symbol} = {current:.6g}, R' = {value:.6g}"
            )
    return 0


# ------------------------------------------------------------------- plot


def cmd_plot(args) -> int:
    """Draw a 2-D slice of a compiled monitor's state space (`dlreward.plot`)."""
    from .plot import FORMATS, POINTS, slice_of, write

    outputs = args.output or [Path(args.file).stem + ".png"]
    for output in outputs:  # before compiling: a refusal costs nothing
        if Path(output).suffix.lower() not in FORMATS:
            raise MxError(f"-o {output}: the suffix names the format: {', '.join(FORMATS)}")
    # a reward's extra arguments, as `eval` gives them
    extras = {}
    for kind in REWARD_KINDS.values():
        extras[kind.base] = args.goal_reward
        if kind.previous is not None:
            extras[kind.previous] = args.previous_potential
    grid = slice_of(
        args.file,
        args.x,
        args.y,
        _assignments(args.at, "--at"),
        args.x_range,
        args.y_range,
        args.monitor,
        args.reward,
        extras,
        args.points or POINTS,
        _assignments(args.param),
    )
    try:
        write(grid, outputs)
    except OSError as error:
        raise MxError(f"cannot write {error.filename}: {error.strerror}") from None
    print(f"wrote {', '.join(str(o) for o in outputs)}")
    return 0


# ---------------------------------------------------------------- monitor


def _kyx_options(args) -> dict:
    return {
        key: getattr(args, key, None)
        for key in ("entry", "controller", "monitor", "kind", "tolerance")
        if getattr(args, key, None) is not None
    }


def cmd_monitor(args) -> int:
    """Synthesise the controller monitor of a KeYmaera X model and print or write it as .mx."""
    from .build import check_output_path, refuse_overwriting_inputs, write_atomically
    from .kyx import monitor_of

    if args.output is not None:
        refuse_overwriting_inputs({"output": args.output}, [args.file])
    text, synthesis = monitor_of(
        read_source(args.file),
        args.file,
        args.entry,
        args.controller,
        args.monitor,
        args.reduced,
        args.kind or "controller",
        args.tolerance,
    )
    _synthesis_notes({None: synthesis}, args.file)
    _constant_monitor_warning(
        args.monitor or args.controller or "ctrl", synthesis.monitor, args.file
    )
    if args.output is None:
        print(text, end="")
        return 0
    check_output_path(Path(args.output), "output")
    try:
        write_atomically(Path(args.output), text)
    except OSError as error:
        raise MxError(f"cannot write {args.output}: {error.strerror}") from None
    print(
        f"wrote {args.output}: the {synthesis.monitor_kind} monitor of {synthesis.origin}, "
        f"frame {{{', '.join(synthesis.bound)}}}"
    )
    return 0


# ---------------------------------------------------------------- convert


def cmd_convert(args) -> int:
    """Write a model (a KeYmaera 3 problem file, or any file dlreward reads) as a KeYmaera X
    archive, checked to read back as the same entries."""
    from .build import check_output_path, refuse_overwriting_inputs, write_atomically
    from .kyx import archive, parse_archive

    refuse_overwriting_inputs({"output": args.output}, [args.file])
    entries = parse_archive(read_source(args.file), args.file)
    text = archive.archive_text(entries)
    archive.reads_back(entries, text, lambda again: parse_archive(again, args.file))
    check_output_path(Path(args.output), "output")
    try:
        write_atomically(Path(args.output), text)
    except OSError as error:
        raise MxError(f"cannot write {args.output}: {error.strerror}") from None
    print(
        f"wrote {args.output}: {len(entries)} KeYmaera X archive entr"
        f"{'y' if len(entries) == 1 else 'ies'} ({', '.join(e.name for e in entries)})"
    )
    return 0


# ------------------------------------------------------------------ check


def cmd_check(args) -> int:
    from .tools.check_generated import check

    return check(Path(args.models), Path(args.generated), args.update)


# ----------------------------------------------------------------- parser


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dlreward",
        description="Reward code for reinforcement learning from verified "
        "ModelPlex monitors (KeYmaera X): compile .mx monitors to numba reward modules, and "
        "run the paper's LongiControl experiment.",
    )
    parser.add_argument("--version", action="version", version=f"dlreward {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_compile(commands)
    _add_monitor(commands)
    _add_convert(commands)
    _add_show(commands)
    _add_eval(commands)
    _add_plot(commands)
    _add_check(commands)
    _add_experiment_commands(commands)
    return parser


def _command(commands, name, summary, handler, description=""):
    """The subcommand `name` (its one-line `summary` in `dlreward --help`), run by `handler`."""
    sub = commands.add_parser(name, help=summary, description=description or summary)
    sub.set_defaults(handler=handler)
    return sub


def _add_compile(commands) -> None:
    p = _command(
        commands,
        "compile",
        "compile an .mx file or a KeYmaera X model to a reward module",
        cmd_compile,
        "Compile FILE.mx (or a KeYmaera X model FILE.kyx/.key, through its synthesised "
        "controller monitor) into a standalone reward module (and, with --test, its "
        "generated sign test). Nothing is written unless everything compiled.",
    )
    p.add_argument("file", help="the .mx source or .kyx/.key model")
    p.add_argument("-o", "--output", required=True, help="the generated module (.py)")
    p.add_argument("--test", help="also write the generated sign test (.py) here")
    p.add_argument(
        "--target",
        choices=targets(),
        default="numba",
        help="the back end: numba (default): scalar and batch functions; jax: pure "
        "jax.numpy functions (jit, vmap, grad); torch: functions of tensors",
    )
    p.add_argument(
        "--param",
        action="append",
        type=assignment,
        metavar="NAME=VALUE",
        help="override a parameter's declared value (repeatable)",
    )
    p.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="print warnings and errors only (no sign-test summary, Def. 4 lines or 'wrote')",
    )
    _add_kyx_options(p)


def _add_monitor(commands) -> None:
    p = _command(
        commands,
        "monitor",
        "synthesise a KeYmaera X model's controller monitor as .mx",
        cmd_monitor,
        "Read a KeYmaera X archive (.kyx) or problem file (.key), take the loop body of "
        "its problem A -> [{ctrl; plant}*]S (or a problem <ctrl>(xpost = x & ...) as "
        "it is), synthesise ModelPlex's controller monitor <ctrl; plant for duration "
        "0> /\\ x = xpost over every variable the body binds by the dL axioms and "
        "print it as an .mx file in KeYmaera X syntax.",
    )
    p.add_argument("file", help="the KeYmaera X model (.kyx, .key)")
    p.add_argument("-o", "--output", help="write the .mx file here (default: print it)")
    _add_kyx_options(p)
    p.add_argument(
        "--reduced",
        action="store_true",
        help="the weaker monitor <ctrl> /\\ x = xpost over BV(ctrl) only: no frame "
        "for the plant's variables, no evolution domain (it accepts transitions "
        "the model does not allow)",
    )


def _add_convert(commands) -> None:
    p = _command(
        commands,
        "convert",
        "write a KeYmaera 3 problem file as a KeYmaera X archive",
        cmd_convert,
        "Read a KeYmaera 3 problem file (.key: \\functions, \\programVariables, \\problem; "
        "or any model dlreward reads) and write it as a KeYmaera X archive (ArchiveEntry ... "
        "End.) that dlreward and KeYmaera X read: the same definitions, program variables "
        "and problem, so the same monitor (docs/keymaera3.md).",
    )
    p.add_argument("file", help="the model (.key, .kyx)")
    p.add_argument("-o", "--output", required=True, help="the KeYmaera X archive (.kyx)")


def _add_show(commands) -> None:
    p = _command(
        commands,
        "show",
        "print a compiler stage as readable math",
        cmd_show,
        "Print one stage of the compiler: the parsed monitor with its atoms, the "
        "normal form, Q (Def. 2), the scaled safety rewards, or the rewards.",
    )
    p.add_argument("file", help="the .mx source or .kyx/.key model")
    p.add_argument("--stage", choices=STAGES, default="q", help="which stage (default: q)")
    p.add_argument(
        "--param",
        action="append",
        type=assignment,
        metavar="NAME=VALUE",
        help="override a parameter (repeatable)",
    )


def _add_eval(commands) -> None:
    p = _command(
        commands,
        "eval",
        "evaluate monitors and rewards at one state",
        cmd_eval,
        "Compile (cached) and evaluate every monitor, safety reward and reward of "
        "FILE.mx (or .kyx/.key) at the state given by --at, one NAME=VALUE per "
        "argument.",
    )
    p.add_argument("file", help="the .mx source or .kyx/.key model")
    p.add_argument(
        "--at",
        nargs="+",
        required=True,
        type=assignment,
        metavar="NAME=VALUE",
        help="the monitor arguments, by their .mx names (apost for a+)",
    )
    p.add_argument(
        "--goal-reward",
        type=float,
        default=0.0,
        help="R_G for logical constraint rewards, R for potential shaping",
    )
    p.add_argument(
        "--previous-potential",
        type=float,
        default=0.0,
        help="Φ of the previous transition, for potential shaping",
    )
    p.add_argument(
        "--param",
        action="append",
        type=assignment,
        metavar="NAME=VALUE",
        help="override a parameter (repeatable)",
    )


def _add_plot(commands) -> None:
    p = _command(
        commands,
        "plot",
        "draw a 2-D slice of a monitor: Q, its zero line, the deciding atoms",
        cmd_plot,
        "Compile FILE (cached) and draw one monitor over a grid of two of its arguments, the "
        "others fixed by --at: Q (Def. 2) as a colour field centred at 0 with the verdict "
        "boundary Q = 0 as a black line, the regions where each atom decides Q with their "
        "labels, and with --reward that reward beside it.",
    )
    p.add_argument("file", help="the .mx source or .kyx/.key model")
    p.add_argument(
        "--x",
        required=True,
        metavar="AXIS",
        help="the horizontal axis: an argument (v, a+) or the difference of two "
        "(e-p: e = p + value, p from --at or the other axis)",
    )
    p.add_argument("--y", required=True, metavar="AXIS", help="the vertical axis, as --x")
    p.add_argument(
        "--at",
        nargs="+",
        type=assignment,
        metavar="NAME=VALUE",
        help="the arguments no axis sets, as for eval (a+=1 or apost=1)",
    )
    p.add_argument(
        "--x-range",
        nargs=2,
        type=float,
        metavar=("LOW", "HIGH"),
        help="default: around the value --at gives the axis (c +- max(|c|, 1)), else -10 10",
    )
    p.add_argument("--y-range", nargs=2, type=float, metavar=("LOW", "HIGH"), help="as --x-range")
    p.add_argument(
        "--points",
        nargs=2,
        type=int,
        metavar=("NX", "NY"),
        help="grid points along x and y (default: 201 161)",
    )
    p.add_argument("--monitor", help="which monitor (default: the only one, or the reward's)")
    p.add_argument("--reward", help="also draw this reward of the file (LCR, PBRS, ...)")
    p.add_argument(
        "--goal-reward",
        type=float,
        default=0.0,
        help="R_G for a logical constraint reward, R for potential shaping",
    )
    p.add_argument(
        "--previous-potential",
        type=float,
        default=0.0,
        help="Φ of the previous transition, for potential shaping",
    )
    p.add_argument(
        "--param",
        action="append",
        type=assignment,
        metavar="NAME=VALUE",
        help="override a parameter (repeatable)",
    )
    p.add_argument(
        "-o",
        "--output",
        action="append",
        metavar="FILE",
        help="the picture; its suffix names the format (.png, .svg, .pdf); repeat "
        "for several (default: FILE's name with .png)",
    )


def _add_check(commands) -> None:
    p = _command(
        commands,
        "check",
        "fail if generated/ differs from a recompile",
        cmd_check,
        "Recompile every models/*.mx and models/*.kyx and compare with the committed "
        "modules and sign tests in generated/ byte for byte. Files made with another "
        "toolchain (z3, sympy, mpmath: their headers say which) may differ where those "
        "versions explain it; then both sign tests must pass.",
    )
    p.add_argument("--models", default="models", help="folder of .mx and .kyx sources")
    p.add_argument("--generated", default="generated", help="folder of generated files")
    p.add_argument("--update", action="store_true", help="rewrite the stale files")


def _add_kyx_options(p) -> None:
    p.add_argument("--entry", help="the archive entry (KeYmaera X models; default: the first)")
    p.add_argument(
        "--controller",
        help="the HP definition to monitor (default: the problem's loop body before the plant)",
    )
    p.add_argument("--monitor", help="the monitor's name (default: the controller's, or ctrl)")
    p.add_argument(
        "--kind",
        choices=("controller", "model", "plant"),
        help="controller (default): did the agent choose an action the model allows "
        "(the plant for duration 0); model: did the world then move as the model "
        "says, <ctrl; plant> with each ODE by its solution, over the states "
        "before the choice and one control cycle later; plant: the same with "
        "the controller's choices free",
    )
    p.add_argument(
        "--tolerance",
        type=float,
        metavar="EPS",
        help="declare `tolerance EPS;`: every equality holds within |θ| <= EPS (a "
        "model monitor compares measured states; docs/semantics.md)",
    )


def _add_experiment_commands(commands) -> None:
    try:
        from .experiments.commands import add_parsers
    except ModuleNotFoundError as missing:
        inside_harness = (missing.name or "").startswith("dlreward.") and missing.name not in (
            "dlreward.experiments",
            "dlreward.experiments.commands",
        )
        if inside_harness:
            raise
        return  # a compiler-only checkout, or the `train` extra is not installed

    add_parsers(commands)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        status = args.handler(args)
        sys.stdout.flush()  # here, where a closed pipe is caught, not at the interpreter's exit
        return status
    except MxError as error:
        print(error, file=sys.stderr)
        return 1
    except CompilerBug as bug:
        print(f"internal error (a bug in dlreward, please report it): {bug}", file=sys.stderr)
        return 3
    except ValueError as error:  # raised by generated code for NaN/infinite inputs
        print(f"error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return _stdout_closed()


def _stdout_closed() -> int:
    """The reader of our output went away (`dlreward show ... | head -1`): stop quietly, as a
    command killed by SIGPIPE does (status 141), and point stdout at /dev/null so that the
    interpreter's flush at exit does not raise the same error again."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)
    return 141


if __name__ == "__main__":
    sys.exit(main())
