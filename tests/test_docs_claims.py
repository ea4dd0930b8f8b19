"""What the README and docs/ say, checked against the code, so the docs cannot drift:

* every command line they show parses with the real ``usdsmile`` parser (flags, choices);
* every flag a command has is documented (README synopsis or the command's docs page);
* every ``usdsmile.…`` name they mention imports (module, function, class or constant);
* every ``USDSMILE_…`` variable they name is read by the code, and every one the code
  reads is documented;
* every relative link points at a file of the repository.

The figures the docs give are not here: they come from the benches under bench/, which
print them with their baselines.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import re
import shlex

import pytest

from conftest import ROOT

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "samples" / "README.md",
        ROOT / "schema" / "README.md"]
DOCS = [d for d in DOCS if d.is_file()]


def _text(path) -> str:
    return path.read_text(encoding="utf-8")


def _code_blocks(text: str) -> list[str]:
    return re.findall(r"```(?:sh|bash|console|text)?\n(.*?)```", text, flags=re.S)


def _command_lines() -> list[tuple[str, str]]:
    """(doc, line) for every concrete ``usdsmile ...`` line in a code block (synopses excluded)."""
    out = []
    for doc in DOCS:
        for block in _code_blocks(_text(doc)):
            for raw in block.splitlines():
                line = re.split(r"\s{2,}", raw.strip().lstrip("$ "))[0].strip()  # no comment column
                if not line.startswith("usdsmile ") or any(c in line for c in "[]|…{}<>"):
                    continue  # a synopsis (optional parts, alternatives) or prose
                if line.split()[1].isupper() or ":" in line.split()[1]:
                    continue  # "usdsmile COMMAND: error: ..." (a message, not a command)
                out.append((doc.relative_to(ROOT).as_posix(), line))
    return out


def _parse(argv: list[str]):
    from usdsmile.cli import build_parser

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            return build_parser().parse_args(argv), ""
        except SystemExit as exc:
            return None, f"exit {exc.code}: {err.getvalue().strip()[-300:]}"


COMMAND_LINES = _command_lines()


def test_the_docs_show_commands_at_all():
    assert len(COMMAND_LINES) >= 10, COMMAND_LINES


@pytest.mark.parametrize("doc, line", COMMAND_LINES, ids=[f"{d}:{l[:50]}" for d, l in COMMAND_LINES])
def test_every_command_line_in_the_docs_parses(doc, line):
    argv = shlex.split(line.replace("$(usdsmile schema-path)", "x"))[1:]
    argv = [a for a in argv if a not in ("\\",)]
    args, why = _parse(argv)
    assert args is not None, f"{doc}: `{line}` does not parse: {why}"


def _parsers() -> dict[str, object]:
    from usdsmile.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return dict(sub.choices)


def _flags(parser) -> set[str]:
    return {opt for action in parser._actions for opt in action.option_strings
            if opt.startswith("--") and opt not in ("--help",)}


def _options(parser) -> list[list[str]]:
    """Each option's spellings (``-o``/``--output`` is one option), --help aside."""
    return [a.option_strings for a in parser._actions if a.option_strings and "--help" not in a.option_strings]


def test_every_flag_of_every_command_is_documented():
    readme = _text(ROOT / "README.md")
    missing = []
    for name, parser in _parsers().items():
        page = ROOT / "docs" / f"{name}.md"
        text = readme + (_text(page) if page.is_file() else "")
        for spellings in _options(parser):
            if not any(re.search(r"(?<![\w-])" + re.escape(f) + r"(?![\w-])", text) for f in spellings):
                missing.append(f"usdsmile {name} {'/'.join(spellings)}")
    assert not missing, "document these flags (README or docs/COMMAND.md):\n" + "\n".join(missing)


def test_every_flag_the_docs_give_a_command_exists():
    parsers = _parsers()
    wrong = []
    for doc in DOCS:
        for block in _code_blocks(_text(doc)):
            for raw in block.splitlines():
                words = raw.strip().lstrip("$ ").split()
                if len(words) < 2 or words[0] != "usdsmile" or words[1] not in parsers:
                    continue
                have = _flags(parsers[words[1]]) | {"--help"}
                for flag in re.findall(r"(?<![\w-])--[a-z][\w-]*", raw.split("  #")[0]):
                    if flag not in have:
                        wrong.append(f"{doc.relative_to(ROOT)}: usdsmile {words[1]} {flag}")
    assert not wrong, "\n".join(wrong)


def _dotted_names() -> list[tuple[str, str]]:
    out = set()
    for doc in DOCS:
        for name in re.findall(r"`(usdsmile(?:\.[A-Za-z_][A-Za-z0-9_]*)+)(?:\(|`)", _text(doc)):
            out.add((doc.relative_to(ROOT).as_posix(), name))
    return sorted(out)


@pytest.mark.parametrize("doc, name", _dotted_names())
def test_every_python_name_the_docs_mention_exists(doc, name):
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attr in parts[cut:]:
            assert hasattr(obj, attr), f"{doc}: `{name}`: {'.'.join(parts[:cut])} has no {attr}"
            obj = getattr(obj, attr)
        return
    pytest.fail(f"{doc}: `{name}` does not import")


def _code_env_vars() -> set[str]:
    names = set()
    for py in (ROOT / "usdsmile").rglob("*.py"):
        names |= set(re.findall(r"\"(USDSMILE_[A-Z0-9_]+)\"", py.read_text(encoding="utf-8")))
    return names


def test_environment_variables_in_docs_and_code_agree():
    documented = set()
    for doc in DOCS:
        documented |= set(re.findall(r"USDSMILE_[A-Z0-9_]*[A-Z0-9]", _text(doc)))
    read = _code_env_vars()
    scripts = "".join(p.read_text() for p in (ROOT / "scripts").glob("*") if p.is_file())
    bench = "".join(p.read_text() for p in (ROOT / "bench").glob("*.py"))
    tests = "".join(p.read_text() for p in (ROOT / "tests").glob("*.py"))
    assert not read - documented, f"document these variables: {sorted(read - documented)}"
    unknown = {v for v in documented - read if v not in scripts + bench + tests}
    assert not unknown, f"the docs name variables nothing reads: {sorted(unknown)}"


def test_every_relative_link_in_the_docs_points_at_a_file():
    broken = []
    for doc in DOCS:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", _text(doc)):
            if re.match(r"[a-z]+:", target):
                continue
            if not (doc.parent / target).exists():
                broken.append(f"{doc.relative_to(ROOT)}: ({target})")
    assert not broken, "\n".join(broken)
