"""Every `throwlab …` command in the README's, docs/' and results/studies/efficiency/'s code blocks parses and passes its checks
as written: each is run through ``throwlab.cli.main`` with the work it would start replaced by a
sentinel (as in the CLI fuzz test), from the repository root. A command whose input is a
placeholder (``runs/RUN/policy.pt``) or the output of an earlier documented step (``export/``,
``eval/``) may stop at its one-line "does not exist" error, and only there."""

import re
import shlex
import shutil
from pathlib import Path

import pytest

from conftest import Reached
from throwlab import cli

ROOT = Path(__file__).resolve().parents[1]
# The README, docs/ and the learning-efficiency studies' record (moved out of docs/, its commands
# are the presets' as they are now).
DOCS = [
    ROOT / "README.md",
    *sorted((ROOT / "docs").glob("*.md")),
    ROOT / "results" / "studies" / "efficiency" / "README.md",
]
# Inputs a reader makes first: a placeholder in capitals, or the output of an earlier step.
PRODUCED = re.compile(r"(^|/)[A-Z][A-Z_]*(/|$)|^(runs|tune|export|eval)/")


def documented_commands() -> list[tuple[str, str]]:
    """(doc file, command line) for every `throwlab` command in a code block, continuations joined,
    comments and `&&` chains split off."""
    found = []
    for doc in DOCS:
        for block in re.findall(r"```[a-z]*\n(.*?)```", doc.read_text(), re.S):
            for line in block.replace("\\\n", " ").splitlines():
                for part in line.split("&&"):
                    part = part.split("  #")[0].split(" # ")[0].strip()
                    if part.startswith("throwlab ") and not part.startswith("throwlab: "):
                        found.append((str(doc.relative_to(ROOT)), part))
    return found


COMMANDS = documented_commands()


def test_the_docs_have_commands():
    assert len(COMMANDS) >= 40 and ("README.md", "throwlab train --quick") in COMMANDS


def problem(command: str, capsys) -> str | None:
    """None if ``command`` reaches its work, exits 0, or stops only at a produced input's one-line
    "does not exist" error; otherwise what went wrong."""
    args = shlex.split(command)[1:]
    try:
        code = cli.main(args)
    except Reached:
        return None
    except SystemExit as exit:  # argparse/tyro: an unknown flag or a bad value
        return f"does not parse (exit {exit.code}): {capsys.readouterr().err[-500:]}"
    err = capsys.readouterr().err
    if code == 0:
        return None
    missing = [a for a in args if PRODUCED.search(a) and not (ROOT / a).exists()]
    one_line = err.startswith("throwlab: error: ") and err.count("\n") == 1
    if missing and one_line and any(p.rstrip("/") in err for p in missing):
        return None
    return err


def new_top_dirs(command: str) -> set[Path]:
    """The topmost of each path in ``command`` that does not exist yet in the repository: the
    commands check their output directories before work starts, and must leave them as they were."""
    tops = set()
    for arg in shlex.split(command)[1:]:
        path = (ROOT / arg).resolve()
        if ROOT not in path.parents or path.exists():
            continue
        while not path.parent.exists():
            path = path.parent
        tops.add(path)
    return tops


@pytest.mark.parametrize(("doc", "command"), COMMANDS, ids=[f"{d}:{c[:60]}" for d, c in COMMANDS])
def test_a_documented_command_parses_and_passes_its_checks(doc, command, sentinels, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    made = new_top_dirs(command)
    try:
        assert problem(command, capsys) is None, f"{doc}: `{command}`: {problem(command, capsys)}"
        left = sorted(str(top.relative_to(ROOT)) for top in made if top.exists())
        assert not left, f"{doc}: `{command}` left {left} behind after its checks"
    finally:
        # Leave the repository as it was, even where the assertion above fails.
        for top in made:
            if top.is_dir() and not any(p.is_file() for p in top.rglob("*")):
                shutil.rmtree(top)


def test_a_broken_command_is_caught(sentinels, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    assert "does not parse" in problem("throwlab eval --polcy quadruped_arm-distance-4m", capsys)
    assert "nosuch" in problem("throwlab eval --policy nosuch-policy", capsys)
    assert problem("throwlab play --policy runs/RUN/policy.pt --out mine.mp4", capsys) is None  # a placeholder


def test_ci_runs_the_readmes_install_and_test_command_and_the_slow_tier():
    """`.ci/run` installs as the README's test command does and runs its checks (the fast tier), then
    the slow tier the README names: each step of the README's chain after the venv is a line of it."""
    readme = (ROOT / "README.md").read_text()
    command = next(
        line
        for block in re.findall(r"```bash\n(.*?)```", readme, re.S)
        for line in block.splitlines()
        if "pytest" in line
    )
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    steps = [step.strip() for step in command.split("&&")][2:]  # after `python3 -m venv` and activate
    assert steps[-1] == 'pytest -q -m "not slow"' and "pytest -q -m slow" in readme
    for step in steps:
        assert step in ci_lines, step
    assert ci_lines.index("pytest -q -m slow") > ci_lines.index(steps[-1])
