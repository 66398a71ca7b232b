"""The layering of docs/design.md ("Layers") holds: import-linter's contracts in pyproject.toml pass, every
layer exists, and no two modules import each other in a circle."""

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_hold():
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or shutil.which("lint-imports")
    assert exe, "import-linter is a dev dependency; install with pip install -e .[dev]"
    res = subprocess.run([exe, "--no-cache"], check=False, cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_every_layer_exists_and_every_package_has_one():
    """No optional layer markers: a renamed package breaks the contract; `exhaustive` places new ones."""
    import tomllib

    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    layers = next(c for c in contracts if c["type"] == "layers")
    assert layers["exhaustive"] is True and layers["containers"] == ["simgrasp"]
    names = [n.strip() for row in layers["layers"] for n in row.split("|")]
    assert not any(n.startswith("(") for n in names), names
    packages = sorted(p.name for p in (ROOT / "simgrasp").iterdir() if (p / "__init__.py").is_file())
    assert sorted(names) == packages


def test_no_import_cycle_between_modules():
    """Module-level import graph (every import, inside functions too) is acyclic."""
    import grimp
    import networkx as nx

    graph = grimp.build_graph("simgrasp", cache_dir=None)
    edges = nx.DiGraph()
    for mod in graph.modules:
        edges.add_edges_from((mod, dep) for dep in graph.find_modules_directly_imported_by(mod)
                             if dep.startswith("simgrasp"))
    cycles = list(nx.simple_cycles(edges))
    assert cycles == [], cycles


def test_cli_help_does_not_import_heavy_modules():
    """`simgrasp --help` and every command's `--help` (which imports its module, its stage and tyro)."""
    code = (
        "import contextlib, io, sys; from simgrasp.cli import COMMANDS, main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert main(['--help']) == 0\n"
        "    for name in COMMANDS:\n"
        "        argv = [name, 'list', '--help'] if name == 'assets' else [name, '--help']\n"
        "        assert main(argv) == 0, name\n"
        "heavy = [m for m in ('torch', 'open3d', 'mujoco', 'coacd') if m in sys.modules]\n"
        "print(','.join(heavy))"
    )
    res = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "", f"CLI start-up imported {res.stdout.strip()}"
