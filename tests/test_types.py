"""Types: mypy is clean on the library, and the public API is annotated throughout."""

import dataclasses
import importlib
import inspect
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]
ROOMS = ("atvsteer", "atvsteer.dynamics", "atvsteer.ocp", "atvsteer.studies",
         "atvsteer.scenarios")


def _package_tree(tmp_path: Path) -> Path:
    """The source folders laid out as the installed package (setuptools' package-dir)."""
    pkg = tmp_path / "tree" / "atvsteer"
    pkg.mkdir(parents=True)
    for f in (ROOT / "atvsteer").iterdir():
        if f.suffix in (".py", ".typed"):
            (pkg / f.name).symlink_to(f)
    for room in ("dynamics", "ocp", "closedloop", "studies", "scenarios"):
        (pkg / room).symlink_to(ROOT / room)
    return pkg.parent


def test_mypy_is_clean_on_the_library(tmp_path):
    tree = _package_tree(tmp_path)
    proc = subprocess.run([sys.executable, "-m", "mypy", "--config-file",
                           str(ROOT / "pyproject.toml"), "--cache-dir",
                           str(tmp_path / "cache"), "-p", "atvsteer"],
                          cwd=tree, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "Success: no issues found" in proc.stdout


def _missing(fn, qual: str) -> list[str]:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):  # a builtin: nothing of ours to annotate
        return []
    out = [f"{qual}({n})" for n, p in sig.parameters.items()
           if n not in ("self", "cls") and p.annotation is inspect.Parameter.empty]
    if sig.return_annotation is inspect.Signature.empty and not qual.endswith("__init__"):
        out.append(f"{qual} -> ?")
    return out


def _public_callables():
    for room in ROOMS:
        mod = importlib.import_module(room)
        for name in mod.__all__:
            obj = getattr(mod, name)
            if inspect.isfunction(obj):
                yield f"{room}.{name}", obj
            elif inspect.isclass(obj) and obj.__module__.startswith("atvsteer"):
                for attr, value in vars(obj).items():
                    if attr.startswith("_") and attr != "__init__":
                        continue
                    if attr == "__init__" and dataclasses.is_dataclass(obj):
                        continue  # made from the annotated fields
                    fn = value.fget if isinstance(value, property) else getattr(
                        value, "__func__", value)
                    if inspect.isfunction(fn) and fn.__module__.startswith("atvsteer"):
                        yield f"{room}.{name}.{attr}", fn


def test_every_public_function_and_method_is_annotated():
    missing = [m for qual, fn in _public_callables() for m in _missing(fn, qual)]
    assert not missing, missing


def test_the_check_sees_the_api():
    names = {q for q, _ in _public_callables()}
    assert {"atvsteer.ocp.solve", "atvsteer.dynamics.simulate",
            "atvsteer.ocp.Path.to_frenet", "atvsteer.studies.Store.export_csv"} <= names
    assert _missing(lambda a, b=1: a, "f") == ["f(a)", "f(b)", "f -> ?"]


def test_the_package_says_it_is_typed():
    assert (ROOT / "atvsteer" / "py.typed").exists()
    import tomllib

    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "py.typed" in data["tool"]["setuptools"]["package-data"]["atvsteer"]
