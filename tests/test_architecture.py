"""The layers of docs/architecture.md, enforced: every module is assigned to a layer by that
table, and none imports (at module or function level) a module of a higher layer."""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "throwlab"
THIRD_PARTY_NOT_IN_DEPLOY = ("torch", "tensordict", "rsl_rl", "mujoco", "warp", "mujoco_warp", "matplotlib", "optuna")


def layers() -> list[tuple[int, list[str]]]:
    """(layer number, [module or package names]) from the table in docs/architecture.md."""
    rows = []
    for line in (ROOT / "docs" / "architecture.md").read_text().splitlines():
        m = re.match(r"\| (\d+) \w+ \| (.+?) \|", line)
        if m:
            rows.append((int(m.group(1)), re.findall(r"`([\w.]+)`", m.group(2))))
    return rows


def layer_of(module: str, table) -> int | None:
    """The layer of ``module`` (dotted, without the ``throwlab.`` prefix): its own entry or its package's."""
    for number, names in table:
        if any(module == n or module.startswith(n + ".") for n in names):
            return number
    return None


def modules() -> dict[str, Path]:
    out = {}
    for path in SRC.rglob("*.py"):
        parts = path.relative_to(SRC).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        if name:
            out[name] = path
    return out


def imports(path: Path, module: str) -> set[str]:
    """Every module ``path`` imports, absolute and dotted (``throwlab.x`` for throwlab's)."""
    found = set()
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the package
                base = ["throwlab", *package[: len(package) - node.level + 1]]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.add(target)
            if target == "throwlab" or node.level:  # `from throwlab import train`: a module each
                found.update(f"{target}.{a.name}" for a in node.names)
    return found


def test_the_table_parses_and_names_real_modules():
    table = layers()
    assert [n for n, _ in table] == list(range(9))
    known = modules()
    for _, names in table:
        for name in names:
            assert any(m == name or m.startswith(name + ".") for m in known), f"{name} is in the table but not in src/"


def test_every_module_has_a_layer_and_imports_only_downward():
    table = layers()
    problems = []
    for module, path in sorted(modules().items()):
        own = layer_of(module, table)
        if own is None:
            problems.append(f"{module}: not in docs/architecture.md's table")
            continue
        for target in imports(path, module):
            if not target.startswith("throwlab."):
                continue
            theirs = layer_of(target.removeprefix("throwlab."), table)
            if theirs is not None and theirs > own:
                problems.append(f"{module} (layer {own}) imports {target} (layer {theirs})")
    assert not problems, "\n".join(problems)


def test_deploy_imports_no_simulator_or_learning_library():
    for module, path in modules().items():
        if module == "deploy" or module.startswith("deploy."):
            heavy = {t for t in imports(path, module) if t.split(".")[0] in THIRD_PARTY_NOT_IN_DEPLOY}
            assert not heavy, f"throwlab.{module} imports {sorted(heavy)}"


@pytest.mark.parametrize(
    ("module", "line", "offender"),
    [
        ("deploy.runtime", "from throwlab.sim2sim import MujocoRobot", "sim2sim"),
        ("tasks.throw.env", "    from throwlab.train import make_preset", "train"),  # function-level
        ("evaluate", "from throwlab import cli", "cli"),
    ],
)
def test_an_upward_import_is_caught(tmp_path, module, line, offender):
    """The check itself: the same scan over a copy of a module with one upward import added."""
    path = modules()[module]
    source = path.read_text()
    if line.startswith("    "):
        source += "\n\ndef _probe():\n" + line + "\n"
    else:
        source = line + "\n" + source
    copy = tmp_path / path.name
    copy.write_text(source)
    table = layers()
    upward = [
        t
        for t in imports(copy, module)
        if t.startswith("throwlab.") and layer_of(t[9:], table) > layer_of(module, table)
    ]
    assert any(t.startswith(f"throwlab.{offender}") for t in upward), upward


def test_the_source_tree_in_the_docs_names_every_module_and_only_real_ones():
    """docs/robots-and-physics.md's source tree: every module file and package of src/throwlab is
    named there (a package's modules by file name), and every ``*.py`` it names exists."""
    text = (ROOT / "docs" / "robots-and-physics.md").read_text()
    tree = text.split("## The source tree", 1)[1].split("```")[1]
    real = {p.relative_to(SRC) for p in SRC.rglob("*.py") if p.name != "__init__.py" and "shipped" not in p.parts}
    missing = sorted(str(p) for p in real if p.name not in tree)
    missing += sorted(
        f"{d.name}/" for d in SRC.iterdir() if d.is_dir() and "__" not in d.name and f"{d.name}/" not in tree
    )
    assert not missing, f"modules the docs' source tree does not name: {missing}"
    names = {p.name for p in real}
    invented = sorted(set(re.findall(r"[\w]+\.py", tree)) - names)
    assert not invented, f"the docs' source tree names files that do not exist: {invented}"
