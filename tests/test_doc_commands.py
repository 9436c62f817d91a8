"""Every command the documentation quotes is one a user can run as written (parsed, never run).

README.md and docs/*.md quote commands beside their figures: in fenced shell blocks, in indented
blocks, and in inline code spans (a span may wrap across lines); each benchmark's docstring (its
--help) shows its usage. Each `python benchmarks/NAME.py
ARGS` must name a script that exists and whose `make_parser()` accepts ARGS; each `swarm-bullet
...` (or `python -m swarm_bullet ...`) the CLI's parser; `python -m swarm_bullet.regress ...` its
own. Then what argparse leaves to the script: every `--params` key is a field of the named
controller's parameters (the law's when none is named), every `--set` / `--versus` KEY a
BulletSettings field, faults.py's `--conditions` and `--late-fields` names it knows, a shipped
scenario or sweep named by `run` / `sweep` exists.

How the documentation's shorthand is read:
- a placeholder (DIR, N, FILE, DIR1,DIR2, $s, <...>, {...}) stands for any value of its argument;
- `... ARGS` is the same program as the nearest command before it in the same file;
- a usage synopsis (`[--seed S]`, `[MORE.urdf ...]`) is read with every optional part given;
- a span of the program and subcommand names alone (`swarm-bullet sweep`) names the command: only
  the names are checked;
- options quoted alone (`--seeds 40`, `--params '{"hop_sequence": 8}'`) are checked with the program
  of the command before them in the same file, else with any program of the package that takes them
  (then its values too); a lone option name (`--baseline`) only for being one of some program's;
- options are spelled in full (argparse would take `--seed` for `--seeds`; a doc should not);
- a parameter the code lists as removed (ControllerSpec.removed_params, with the last commit that
  has it) is accepted only where the paragraph around the command names that commit: the command is
  meant to be run at that commit. Any other unknown key fails.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import importlib.util
import io
import json
import re
import shlex
import sys
from dataclasses import dataclass, fields
from functools import cache
from pathlib import Path

import pytest

from swarm_bullet.cli import build_parser
from swarm_bullet.controllers import CONTROLLERS
from swarm_bullet.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: Stale commands, exactly as extracted, each waiting for its fix in the docs (a listed command is an
#: expected failure until it is fixed). This list must be empty: remove a line with its fix.
KNOWN_STALE: set[str] = set()

FENCE = re.compile(r"^```(\w*)\n(.*?)^```[^\n]*$", re.S | re.M)
SHELL_FENCES = {"", "sh", "bash", "shell", "console"}
SPAN = re.compile(r"`([^`]+)`")
#: where a command of ours may start (a span or a block line is read only if it has one)
LOOKS_LIKE = re.compile(r"\bpython3? +(?:benchmarks/|-m +swarm_bullet)|\bswarm-bullet\b|^\.\.\. +-|^--[a-z]")
BLOCK_LINE = re.compile(r"^ {4,}(?=(?:\w+=\S+ +)*(?:nice|xvfb-run|python3?|swarm-bullet)\b)(.*)$", re.M)
PLACEHOLDER = re.compile(r"[A-Z][A-Z0-9_]*(?:[.,:/](?:[A-Za-z0-9_]+|\.\.\.))*|.*\$.*|<[^>]*>|\{\.\.\.\}|\.\.\.")
SHELL_OPERATORS = set(";&|()<>")


@dataclass(frozen=True)
class Command:
    where: str                 # FILE:LINE
    text: str                  # as written, whitespace joined
    kind: str                  # bench, cli, regress; flags (options quoted alone), unreadable
    program: str               # the benchmark's name for kind bench
    args: tuple[str, ...]
    context: str               # the paragraph around it (for a block: the block and the paragraph before)
    prior: Command | None = None    # for flags: the command before it in the same file


def _blank(text: str, match: re.Match) -> str:
    """`text` with `match` cut out but its line breaks kept, so line numbers stay."""
    return text[:match.start()] + "\n" * match.group(0).count("\n") + text[match.end():]


def _paragraphs(text: str) -> list[tuple[int, str]]:
    """(first line number, text) of each run of non-blank lines."""
    out, start, lines = [], None, text.split("\n")
    for k, line in enumerate(lines + [""]):
        if line.strip() and start is None:
            start = k
        elif not line.strip() and start is not None:
            out.append((start + 1, "\n".join(lines[start:k])))
            start = None
    return out


def _context(paragraphs: list[tuple[int, str]], line: int, before: bool) -> str:
    """The paragraph holding `line`, and with `before` the one before it too."""
    k = max((i for i, (first, _) in enumerate(paragraphs) if first <= line), default=0)
    return "\n".join(text for _, text in paragraphs[max(0, k - before):k + 1])


def _logical_lines(block: str, first_line: int):
    """(line number, text) of a shell block's lines, a trailing backslash joining the next."""
    pending, start = "", first_line
    for k, line in enumerate(block.split("\n")):
        if not pending:
            start = first_line + k
        if line.rstrip().endswith("\\"):
            pending += line.rstrip()[:-1] + " "
            continue
        yield start, pending + line
        pending = ""
    if pending:
        yield start, pending


def _strip_prefix(tokens: list[str]) -> list[str]:
    """Drop what runs the command rather than is it: VAR=1, nice -n 5, xvfb-run -a, a loop's `do`."""
    while tokens:
        head = tokens[0]
        if re.fullmatch(r"[A-Za-z_]\w*=\S*", head) or head in ("do", "then", "time", "exec"):
            tokens = tokens[1:]
        elif head == "nice":
            tokens = tokens[3:] if tokens[1:2] == ["-n"] else tokens[1:]
        elif head == "xvfb-run":
            tokens = tokens[2:] if tokens[1:2] == ["-a"] else tokens[1:]
        else:
            return tokens
    return tokens


def _classify(tokens: list[str]) -> tuple[str, str, list[str]] | None:
    """(kind, program, args) of one simple command, None if it is not one of ours."""
    tokens = _strip_prefix(tokens)
    if tokens[:1] in (["python"], ["python3"]) and len(tokens) > 1:
        script = re.fullmatch(r"benchmarks/(\w+)\.py", tokens[1])
        if script:
            return "bench", script.group(1), tokens[2:]
        if tokens[1:3] == ["-m", "swarm_bullet"]:
            return "cli", "swarm-bullet", tokens[3:]
        if tokens[1:3] == ["-m", "swarm_bullet.regress"]:
            return "regress", "swarm_bullet.regress", tokens[3:]
        return None
    if tokens[:1] == ["swarm-bullet"]:
        return "cli", "swarm-bullet", tokens[1:]
    if tokens[:1] == ["..."]:
        return "...", "", tokens[1:]
    if re.match(r"--[a-z]", tokens[0]):
        return "flags", "", tokens
    return None


def _simple_commands(text: str):
    """The simple commands of a shell line (split at ; && | and parentheses), comments dropped."""
    lex = shlex.shlex(text, posix=True, punctuation_chars=";&|()<>")
    lex.whitespace_split = True
    part: list[str] = []
    for token in lex:
        if token and set(token) <= SHELL_OPERATORS:
            yield part
            part = []
        else:
            part.append(token)
    yield part


def _commands_in(where_file: str, line: int, text: str, context: str) -> list[Command]:
    text = " ".join(text.split())
    try:
        parts = [p for p in _simple_commands(text) if p]
    except ValueError as exc:                     # an unbalanced quote: nobody can paste it
        return [Command(f"{where_file}:{line}", text, "unreadable", "", (str(exc),), context)]
    found = []
    for part in parts:
        got = _classify(part)
        if got:
            found.append(Command(f"{where_file}:{line}", text, got[0], got[1], tuple(got[2]), context))
    return found


def doc_commands(name: str, text: str) -> list[Command]:
    """Every command of ours quoted in one markdown file's text, in the order of its lines."""
    paragraphs = _paragraphs(text)
    found: list[Command] = []
    for match in list(FENCE.finditer(text)):
        if match.group(1) in SHELL_FENCES:
            first = text.count("\n", 0, match.start(2)) + 1
            for line, logical in _logical_lines(match.group(2), first):
                if LOOKS_LIKE.search(logical):
                    found += _commands_in(name, line, logical, _context(paragraphs, line, True))
    for match in reversed(list(FENCE.finditer(text))):
        text = _blank(text, match)
    indented = "\n".join(m.group(1) if m else "" for m in map(BLOCK_LINE.match, text.split("\n")))
    for line, logical in _logical_lines(indented, 1):
        if logical.strip() and "`" not in logical and LOOKS_LIKE.search(logical):
            found += _commands_in(name, line, logical, _context(paragraphs, line, True))
    text = BLOCK_LINE.sub("", text)
    for first, para in _paragraphs(text):
        for match in SPAN.finditer(para):
            if LOOKS_LIKE.search(" ".join(match.group(1).split())):
                line = first + para.count("\n", 0, match.start())
                found += _commands_in(name, line, match.group(1), _context(paragraphs, line, False))
    found.sort(key=lambda c: int(c.where.rsplit(":", 1)[1]))
    return _resolve_ellipses(found)


def _resolve_ellipses(commands: list[Command]) -> list[Command]:
    """`... ARGS` as the program of the command before it (in the same file); options alone remember it."""
    out, last = [], None
    for c in commands:
        if c.kind == "...":
            if last is None:
                c = Command(c.where, c.text, "unreadable", "", ("'...' with no command before it",), c.context)
            else:
                c = Command(c.where, c.text, last.kind, last.program, c.args, c.context)
        elif c.kind == "flags":
            c = Command(c.where, c.text, c.kind, c.program, c.args, c.context, last)
        if c.kind in ("bench", "cli", "regress"):
            last = c
        out.append(c)
    return out


def all_commands() -> list[Command]:
    """The commands of the docs, and of each benchmark's docstring (its --help)."""
    found = [c for path in DOCS for c in doc_commands(path.name, path.read_text(encoding="utf-8"))]
    for path in sorted(BENCHMARKS.glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        doc = ast.get_docstring(tree) or ""
        if doc:                                       # its lines numbered as in the file
            found += doc_commands(f"benchmarks/{path.name}", "\n" * (tree.body[0].lineno - 1) + doc)
    return found


# ---------------------------------------------------------------- parsing


def _synopsis(args: tuple[str, ...]) -> list[str]:
    """A usage line's optional parts as if given: [--seed S] -> --seed S; `...` (more of the same) dropped."""
    if not any(a.startswith("[") for a in args):
        return [a for a in args if a != "..."]
    out = []
    for a in args:
        if not a.startswith(("{", "'")):
            a = a.lstrip("[").rstrip("]")
        if a and a != "...":
            out.append(a)
    return out


class _AnyPlaceholder(list):
    """A choices list that also holds every placeholder."""

    def __contains__(self, value) -> bool:
        return isinstance(value, str) and PLACEHOLDER.fullmatch(value) is not None or list.__contains__(self, value)


def _lenient(parser: argparse.ArgumentParser, partial: bool) -> argparse.ArgumentParser:
    """`parser` (and its subcommands) taking a placeholder wherever a value goes and only full option
    names; with `partial` (options quoted alone) nothing is required."""
    parser.allow_abbrev = False
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in set(action.choices.values()):
                _lenient(sub, partial)
            continue
        if partial:
            action.required = False
        if action.type is not None and not getattr(action.type, "lenient", False):
            def convert(text, _type=action.type):
                return text if PLACEHOLDER.fullmatch(text) else _type(text)
            convert.lenient, convert.__name__ = True, getattr(action.type, "__name__", "value")
            action.type = convert
        if action.choices is not None:
            action.choices = _AnyPlaceholder(action.choices)
    return parser


def _subparser(parser: argparse.ArgumentParser, name: str) -> argparse.ArgumentParser | None:
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return subs[0].choices.get(name) if subs else None


def _subcommand_path(parser: argparse.ArgumentParser, args) -> list[str]:
    """The leading args that name subcommands (`robot check` of `robot check ROBOT`)."""
    path = []
    for arg in args:
        parser = _subparser(parser, arg)
        if parser is None:
            break
        path.append(arg)
    return path


def _parse(parser: argparse.ArgumentParser, args: list[str], partial: bool = False):
    """(namespace, None) or (None, argparse's message); --help is fine (namespace None, no message)."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            return _lenient(parser, partial).parse_args(args), None
    except SystemExit as exc:
        lines = err.getvalue().strip().splitlines()
        return None, (None if exc.code == 0 else (lines[-1] if lines else f"exit {exc.code}"))
    except InputError as exc:
        return None, str(exc)


@cache
def benchmark(name: str):
    """benchmarks/NAME.py imported as a module (its helpers pool.py etc. importable as the script has them)."""
    sys.path.insert(0, str(BENCHMARKS))
    try:
        spec = importlib.util.spec_from_file_location(f"doc_command_{name}", BENCHMARKS / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module               # a dataclass looks its module up there
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(BENCHMARKS))
    return module


# ---------------------------------------------------------------- values argparse does not check


def _field_names(cls) -> set[str]:
    return {f.name for f in fields(cls)}


@cache
def _bullet_settings() -> set[str]:
    from swarm_bullet.worlds.bullet_engine import BulletSettings

    return _field_names(BulletSettings)


def _is_placeholder(text: str) -> bool:
    return PLACEHOLDER.fullmatch(text) is not None


ANY = object()     # a value written as a placeholder: any value


def _json_params(text: str) -> tuple[dict, str | None]:
    """A --params JSON object; {...} and <...> stand for any; a `...` or a placeholder inside: its keys."""
    if _is_placeholder(text):
        return {}, None
    marked = re.sub(r",\s*\.\.\.\s*(?=})", "", text)                     # {"a": 1, ...}: a is checked
    marked = re.sub(r"(:\s*)([A-Z]\w*)(?=\s*[,}])", r'\1"<any>"', marked)   # {"a": K}: a takes any value
    try:
        data = json.loads(marked)
    except ValueError:
        return {}, f"--params {text!r} is not JSON"
    if not isinstance(data, dict):
        return {}, f"--params {text!r} is not a JSON object"
    return {k: ANY if v == "<any>" else v for k, v in data.items()}, None


def _key_values(items, read=json.loads) -> tuple[dict, list[str]]:
    """KEY=VALUE options read as the benchmark reads them (physics_speed: VALUE in JSON); a placeholder
    VALUE is ANY."""
    out, problems = {}, []
    for item in items or []:
        key, _, value = item.partition("=")
        try:
            out[key] = ANY if _is_placeholder(value) else read(value)
        except ValueError:
            out[key] = ANY
            problems.append(f"{item!r}: the value is not JSON")
    return out, problems


def _param_problems(overrides: dict, controllers: list[str], context: str) -> list[str]:
    """Keys that are no parameter of every one of `controllers`, and values their parameters refuse; a
    removed key passes where the paragraph names its last commit."""
    problems, known = [], set(CONTROLLERS)
    for c in controllers:
        if c not in known and not _is_placeholder(c):
            problems.append(f"unknown controller {c!r}; known: {sorted(known)}")
    specs = [CONTROLLERS[c] for c in controllers if c in known]
    allowed = set.intersection(*(_field_names(s.params_type) for s in specs)) if specs else set()
    removed = {k: commit for s in specs for k, commit in s.removed_params}
    for key in overrides:
        if key in allowed or _is_placeholder(key) or (key in removed and removed[key] in context):
            continue
        if key in removed:
            problems.append(f"parameter {key!r} is removed (last in commit {removed[key]}): name that commit "
                            "beside the command, or drop it")
        else:
            problems.append(f"{key!r} is not a parameter of {'/'.join(controllers)}")
    given = {k: v for k, v in overrides.items() if k in allowed and v is not ANY}
    for spec in specs:
        try:
            spec.make_params("paper-sim", given)
        except InputError as exc:
            problems.append(str(exc))
    return problems


def _settings_problems(items, flag: str) -> list[str]:
    """--set / --versus KEY=VALUE: KEY a BulletSettings field, VALUE one it takes."""
    from swarm_bullet.validation import build
    from swarm_bullet.worlds.bullet_engine import BulletSettings

    options, problems = _key_values(items)
    problems += [f"{flag} {k!r} is not a BulletSettings field" for k in options
                 if k not in _bullet_settings() and not _is_placeholder(k)]
    try:
        build(BulletSettings, {k: v for k, v in options.items() if k in _bullet_settings() and v is not ANY},
              src=flag, where="bullet.")
    except InputError as exc:
        problems.append(str(exc))
    return problems


def _listed(text: str | None) -> list[str]:
    return [x.strip() for x in (text or "").split(",") if x.strip() and not _is_placeholder(x.strip())]


def _benchmark_values(name: str, ns: argparse.Namespace, context: str) -> list[str]:
    """What the benchmark itself checks after parsing: params, settings and its own names."""
    law = ["meanshift"]
    controllers = _listed(getattr(ns, "controllers", None)) or _listed(getattr(ns, "controller", None)) or law
    problems = []
    params = getattr(ns, "params", None)
    if isinstance(params, str):
        overrides, bad = _json_params(params)
        problems += ([bad] if bad else []) + _param_problems(overrides, controllers, context)
    elif isinstance(params, list):                    # physics_speed: --params KEY=VALUE, the law's
        overrides, bad = _key_values(params)
        problems += bad + _param_problems(overrides, law, context)
    if getattr(ns, "param", None):                    # official_ral: --param NAME=VALUE, the law's
        overrides, _ = _key_values(ns.param, benchmark(name).param_value)
        problems += _param_problems(overrides, law, context)
    for flag in ("set", "versus"):
        problems += _settings_problems(getattr(ns, flag, None), f"--{flag}")
    problems += _name_problems(ns)
    module = benchmark(name)
    if name == "efficiency":
        problems += [f"--families: unknown family {f!r}" for f in _listed(ns.families) if f not in module.FAMILIES]
    if name == "faults":
        problems += [f"--conditions: unknown condition {c!r}" for c in _listed(ns.conditions)
                     if c not in module.CONDITIONS]
        broadcast = set(CONTROLLERS["meanshift"].broadcast_fields)
        problems += [f"--late-fields: {f!r} is no broadcast field" for f in _listed(ns.late_fields) if f not in broadcast]
    if name == "taskswap_latency":
        for setting in _listed(ns.settings):
            try:
                module.setting_params(setting)
            except SystemExit as exc:
                problems.append(f"--settings: {exc}")
    return problems


def _name_problems(ns: argparse.Namespace) -> list[str]:
    """--shape(s) name built-in shapes (or another accepted form: text:..., a file), --world(s) worlds."""
    from swarm_bullet.shapes.builtins import BUILTIN_SHAPES
    from swarm_bullet.worlds import WORLDS

    problems = []
    for attr, known in (("shapes", BUILTIN_SHAPES), ("shape", BUILTIN_SHAPES), ("world", WORLDS), ("worlds", WORLDS)):
        value = getattr(ns, attr, None)
        items = _listed(value) if isinstance(value, str) else [v for v in value or [] if not _is_placeholder(v)]
        problems += [f"--{attr}: unknown {attr.rstrip('s')} {x!r}" for x in items
                     if x not in known and not re.search(r"[:/.]", x)]
    return problems


def _cli_values(ns: argparse.Namespace) -> list[str]:
    from swarm_bullet.scenario import shipped_names

    scenarios, sweeps = shipped_names()
    for attr, names, what in (("scenario", scenarios, "scenario"), ("sweep", sweeps, "sweep")):
        value = getattr(ns, attr, None)
        if isinstance(value, str) and not _is_placeholder(value) and "/" not in value and not value.endswith(".toml"):
            if value not in names:
                return [f"no shipped {what} {value!r}; shipped: {names}"]
    return []


def _regress_parser() -> argparse.ArgumentParser:
    """swarm_bullet.regress's parser: its main() builds it; stop main there and hand it back."""
    from swarm_bullet import regress

    class Got(Exception):
        pass

    built = {}

    def catch(self, args=None, namespace=None):
        built["parser"] = self
        raise Got

    original = argparse.ArgumentParser.parse_args
    argparse.ArgumentParser.parse_args = catch
    try:
        regress.main([])
    except Got:
        pass
    finally:
        argparse.ArgumentParser.parse_args = original
    return built["parser"]


def _parser_of(kind: str, program: str) -> argparse.ArgumentParser:
    if kind == "bench":
        parser = benchmark(program).make_parser()
        parser.prog = f"benchmarks/{program}.py"
        return parser
    return build_parser() if kind == "cli" else _regress_parser()


def _problems_with(kind: str, program: str, args: list[str], context: str, partial: bool = False) -> list[str]:
    """What the program's parser and its own checks say of `args`."""
    parser = _parser_of(kind, program)
    if kind == "cli" and not partial and _subcommand_path(parser, args) == args:
        return []                                     # `swarm-bullet sweep`: the command named, not run
    ns, error = _parse(parser, args, partial)
    if error or ns is None:
        return [error] if error else []
    return _value_problems(kind, program, ns, context)


def _value_problems(kind: str, program: str, ns: argparse.Namespace, context: str) -> list[str]:
    if kind == "bench":
        return _benchmark_values(program, ns, context)
    if kind == "regress":
        from swarm_bullet.regress import SCENARIOS

        return [f"--only: unknown scenario {s!r}" for s in _listed(ns.only) if s not in SCENARIOS]
    return _cli_values(ns)


@cache
def _programs() -> list[tuple[str, str, tuple[str, ...]]]:
    """(kind, program, subcommand path) of everything a user runs: each benchmark, each CLI command."""
    helpers = {"checkout", "pool", "ros_package"}
    out = [("bench", p.stem, ()) for p in sorted(BENCHMARKS.glob("*.py")) if p.stem not in helpers]

    def leaves(parser, path):
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            out.append(("cli", "swarm-bullet", tuple(path)))
        for name, sub in (subs[0].choices.items() if subs else ()):
            leaves(sub, [*path, name])

    leaves(build_parser(), [])
    return [*out, ("regress", "swarm_bullet.regress", ())]


def _flags_problems(command: Command) -> list[str]:
    """Options quoted alone (`--seeds 40`, `--params '{...}'`): taken by the command before them, or by
    some other program of the package (a lone option name: it exists there)."""
    args, candidates = list(command.args), list(_programs())
    if command.prior is not None:
        prior = command.prior
        path = _subcommand_path(_parser_of(prior.kind, prior.program), prior.args) if prior.kind == "cli" else []
        candidates.insert(0, (prior.kind, prior.program, tuple(path)))
    first = None
    for kind, program, path in candidates:
        if kind == "bench" and not hasattr(benchmark(program), "make_parser"):
            continue
        if len(args) == 1:
            parser = _parser_of(kind, program)
            for name in path:
                parser = _subparser(parser, name)
            if args[0] in parser._option_string_actions:
                return []
            continue
        ns, error = _parse(_parser_of(kind, program), [*path, *args], partial=True)
        if ns is not None:                            # the options are this program's: are their values?
            return _value_problems(kind, program, ns, command.context)
        first = first or error
    return ["no program of the package takes these options" + (f": {first}" if first else "")]


def problems_of(command: Command) -> list[str]:
    """What a user copying `command` would meet: a missing script, a refused flag, an unknown key."""
    if command.kind == "unreadable":
        return [f"cannot be read as a shell command: {command.args[0]}"]
    if command.kind == "flags":
        return _flags_problems(command)
    if command.kind == "bench":
        if not (BENCHMARKS / f"{command.program}.py").is_file():
            return [f"no script benchmarks/{command.program}.py"]
        if not hasattr(benchmark(command.program), "make_parser"):
            return [f"benchmarks/{command.program}.py has no make_parser() to check its flags with"]
    return _problems_with(command.kind, command.program, _synopsis(command.args), command.context)


COMMANDS = all_commands()


@pytest.mark.parametrize("command", COMMANDS, ids=[f"{c.where}:{c.kind}" for c in COMMANDS])
def test_every_documented_command_parses(command):
    problems = problems_of(command)
    if command.text in KNOWN_STALE:
        assert problems, f"{command.where}: fixed, remove it from KNOWN_STALE"
        pytest.xfail("KNOWN_STALE: " + "; ".join(problems))
    assert not problems, f"{command.where}: `{command.text}`: " + "; ".join(problems)


def test_the_checker_refuses_stale_commands():
    doc = """Run `python benchmarks/fig5.py --seeds 3
--no-such-flag` and `... --formation` (fig5 has no --formation), `python benchmarks/gone.py`.

    python benchmarks/physics_speed.py --formation --set physics_hertz=50 --versus workers=2

```sh
nice -n 5 swarm-bullet run no_such_scenario --out DIR
```

Its usage: `swarm-bullet shapes export SHAPE --n N [--spacing L] --out FILE [--spaced]`, and
`--params '{"vacancy_poison": true}'` (a removed field, no commit named),
`python benchmarks/faults.py --conditions "all together,radio 9 m" --params '{"v_max": 1}'`.

The same at commit 5b656a4: `--params '{"vacancy_poison": true}'`; `python benchmarks/fig5.py --seed 3`.
`python benchmarks/fig5.py --shapes star,crossed_arrow --world kinematic,bulet`
`python benchmarks/fig5.py --controllers meanshift,task-swap --params '{"hold_radius": 0.02}'`
`--set contact_polling='"sometimes"' --set workers=K --set workers=two` and `--params '{"hold_radius": -1, "omega_2": X}'`
"""
    found = [(c.where, c.text, problems_of(c)) for c in doc_commands("doc.md", doc)]

    def of(where: str, text: str) -> str:
        (problems,) = [p for w, t, p in found if w == where and t.startswith(text)]
        return "; ".join(problems)

    assert "unrecognized arguments: --no-such-flag" in of("doc.md:1", "python benchmarks/fig5.py")  # wrapped
    assert "unrecognized arguments: --formation" in of("doc.md:2", "...")          # ... is fig5 again
    assert "no script benchmarks/gone.py" in of("doc.md:2", "python benchmarks/gone.py")
    assert of("doc.md:4", "python").startswith("--set 'physics_hertz' is not a BulletSettings field")
    assert "no shipped scenario 'no_such_scenario'" in of("doc.md:7", "nice")
    assert "unrecognized arguments: --spaced" in of("doc.md:10", "swarm-bullet")   # a synopsis' optional part
    assert "removed (last in commit 5b656a4)" in of("doc.md:11", "--params")
    assert of("doc.md:12", "python") == "--conditions: unknown condition 'radio 9 m'"  # v_max is the law's
    assert "unrecognized arguments: --seed 3" in of("doc.md:14", "python")  # --seeds' abbreviation: not its name
    assert of("doc.md:14", "--params") == ""            # the removed field, where the commit that has it is named
    assert of("doc.md:15", "python") == "--shapes: unknown shape 'crossed_arrow'; --world: unknown world 'bulet'"
    assert of("doc.md:16", "python") == "'hold_radius' is not a parameter of meanshift/task-swap"  # every trial's
    assert of("doc.md:17", "--set").startswith("'workers=two': the value is not JSON; --set: bullet.contact_polling "
                                               "must be one of")             # a value it refuses; K: any
    assert "params.hold_radius must be >= 0" in of("doc.md:17", "--params")
    assert len(found) == 14
