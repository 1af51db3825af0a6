"""Packaging: ``pip install .`` puts one package, atvsteer, into site-packages."""

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]
SKIP = shutil.ignore_patterns(".git", ".venv", "results", "build", "*.egg-info", "__pycache__",
                              ".pytest_cache", ".ruff_cache", ".hypothesis", "out", "_build",
                              "auto_examples", "generated", ".mypy_cache")


def test_install_puts_only_atvsteer_at_the_top(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=SKIP)  # a clean copy: no build files in the clone
    # no build isolation: pip builds with the setuptools and wheel of this environment
    # (the [test] extra installs them), so the test needs no package index
    target = tmp_path / "site"
    cmd = [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
           "--no-index", "--target", str(target), str(src)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    top = sorted(p.name for p in target.iterdir())
    importable = [n for n in top if not n.endswith(".dist-info") and n != "bin"]
    assert importable == ["atvsteer"], top
    pkg = target / "atvsteer"
    for sub in ("dynamics", "ocp", "closedloop", "scenarios", "studies"):
        assert (pkg / sub / "__init__.py").exists(), sub
    assert (pkg / "scenarios" / "cases" / "fig11_articulated.toml").exists()
    assert (pkg / "py.typed").exists()  # PEP 561: the package's hints are for its users
    # the installed copy imports as atvsteer.* and knows its version
    code = ("import atvsteer, atvsteer.ocp, atvsteer.studies, atvsteer.scenarios.cli; "
            "print(atvsteer.__version__, atvsteer.dynamics.__file__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path, env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[1].startswith(str(pkg))
