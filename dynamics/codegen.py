"""Compiled CasADi functions, cached on disk: the machinery shared by the simulator and the NLP.

A set of SX functions is written as C by CasADi's code generator, compiled into a
shared library by the system C compiler and loaded with ``casadi.external``. Libraries
live in :func:`cache_dir` under a key that hashes the functions' serialised expression
graphs (their structure, never the numbers passed to them at run time), the source of
the recipe that made them and the CasADi version, so that any later run, in any process,
loads the library instead of compiling it again.

Compiling is done in one of two ways: :func:`compile_now` (the caller waits) and
:func:`compile_in_background` (a detached shell that puts the library in place when it
is done; the caller goes on without it). Both write to temporary names and rename into
place, so a concurrent process never loads a half-written file.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import casadi as ca

__all__ = ["CACHE_ENV", "OPT_LEVEL", "QUICK_LEVEL", "cache_dir", "find_compiler",
           "function_key", "library_path", "write_source", "compile_now",
           "compile_in_background", "BUILDING_TIMEOUT", "BACKGROUND_ENV", "background_builds"]

#: Environment variable naming the cache folder.
CACHE_ENV = "ATVSTEER_CACHE"
#: Optimisation level of the libraries kept for later runs (-O1: half of -O2's compile
#: time, most of its speed on this straight-line code), compiled in the background.
OPT_LEVEL = "-O1"
#: Optimisation level of a compile the caller waits for (-O0: half of -O1's compile
#: time, the code about half as fast).
QUICK_LEVEL = "-O0"
#: A background compile whose marker is older than this (s) is taken as dead.
BUILDING_TIMEOUT = 600.0
#: Environment variable: ``0`` starts no background compile (the optimised libraries
#: and the simulator's code are then not built; a compile the caller waits for still
#: is). For a session that runs each structure once and would only pay for builds it
#: never uses: the test suite sets it, and tests of the background builds unset it.
BACKGROUND_ENV = "ATVSTEER_BACKGROUND_BUILDS"


def background_builds() -> bool:
    """Whether background compiles may start (``$ATVSTEER_BACKGROUND_BUILDS`` is not 0)."""
    return os.environ.get(BACKGROUND_ENV, "1").strip() != "0"


def cache_dir() -> Path:
    """Where compiled libraries are kept.

    ``$ATVSTEER_CACHE`` if set, else ``$XDG_CACHE_HOME/atvsteer``, else
    ``~/.cache/atvsteer``.
    """
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "atvsteer"


def find_compiler() -> str | None:
    """The system C compiler (``$CC``, else cc, gcc or clang on the PATH), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def function_key(functions: Sequence[ca.Function], recipe: str) -> str:
    """A hash of the functions' expression graphs, the recipe text and CasADi's version."""
    h = hashlib.sha256()
    for fn in functions:
        h.update(fn.serialize().encode())
    h.update(recipe.encode())
    h.update(f"casadi {ca.__version__}".encode())
    return h.hexdigest()[:20]


def library_path(folder: Path, prefix: str, key: str, level: str) -> Path:
    """The cached library of ``key`` at optimisation ``level``."""
    return Path(folder) / f"{prefix}_{key}{level}.so"


def write_source(folder: Path, prefix: str, key: str,
                 functions: Sequence[ca.Function]) -> Path:
    """Generate (once) the C source of ``functions`` into the cache; return its path."""
    folder = Path(folder)
    src = folder / f"{prefix}_{key}.c"
    if not src.exists():
        folder.mkdir(parents=True, exist_ok=True)
        part = f"{prefix}_{key}_{os.getpid()}.c"
        cg = ca.CodeGenerator(part, {"with_header": False})
        for fn in functions:
            cg.add(fn)
        cg.generate(str(folder) + os.sep)
        os.replace(folder / part, src)
    return src


def compile_now(cc: str, src: Path, lib: Path, level: str) -> float:
    """Compile ``src`` into ``lib`` at ``level`` and wait; return the wall time, s."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(dir=Path(lib).parent) as tmp:
        out = Path(tmp) / "lib.so"
        subprocess.run([cc, "-shared", "-fPIC", level, str(src), "-o", str(out), "-lm"],
                       check=True, capture_output=True)
        os.replace(out, lib)
    return time.perf_counter() - t0


def compile_in_background(cc: str, src: Path, lib: Path, level: str) -> bool:
    """Start compiling ``src`` into ``lib`` in a detached process; do not wait.

    A marker file next to the library says a compile is under way, so that other
    calls and processes do not start the same one (a marker older than
    :data:`BUILDING_TIMEOUT` is ignored). Returns whether a compile was started.
    """
    if not background_builds():
        return False
    lib = Path(lib)
    marker = lib.with_name(f".{lib.name}.building")
    try:
        if time.time() - marker.stat().st_mtime < BUILDING_TIMEOUT:
            return False
    except FileNotFoundError:
        pass
    marker.touch()
    part = lib.with_name(f".{lib.stem}.{os.getpid()}.so")
    q = shlex.quote
    cmd = (f"{q(cc)} -shared -fPIC {level} {q(str(src))} -o {q(str(part))} -lm && "
           f"mv -f {q(str(part))} {q(str(lib))}; rm -f {q(str(part))} {q(str(marker))}")
    subprocess.Popen(["/bin/sh", "-c", cmd], stdin=subprocess.DEVNULL,
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                     start_new_session=True)
    return True
