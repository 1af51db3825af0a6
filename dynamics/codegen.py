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
place, so a concurrent process never loads a half-written file. Background compiles
run one at a time per cache folder and at a lower CPU priority (``flock`` and
``nice``, where the system has them), so that a session which meets many new
structures does not start a compiler for each at once and starve its own work.

Which of the two a library missing from the cache gets is the process's *build
policy* (:func:`build_policy`): ``"background"`` (the default, for interactive runs:
no run waits for the optimised library) or ``"now"`` (for batch runs such as
``atvsteer reproduce``, which meet each structure many times: the optimised library is
compiled at once and waited for, by one process per library, :func:`compile_once`).
"""

from __future__ import annotations

import contextlib
import fcntl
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
           "compile_in_background", "compile_once", "BUILDING_TIMEOUT", "BACKGROUND_ENV",
           "background_builds", "BUILD_POLICIES", "build_policy", "set_build_policy",
           "policy_set"]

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


#: The build policies (:func:`build_policy`): the first is the default.
BUILD_POLICIES = ("background", "now")
_POLICY = [BUILD_POLICIES[0]]


def build_policy() -> str:
    """The build policy of this process, for libraries missing from the cache.

    ``"background"``: a compile the caller waits for is the quick one, the optimised
    library is built in the background for later runs (the NLP's stage code), or the
    run goes on uncompiled (the simulator's code). ``"now"``: the optimised library is
    compiled now and waited for (:func:`compile_once`), so that a batch of runs of the
    same structures compiles each library once, at the level every run then uses.
    """
    return _POLICY[0]


def set_build_policy(policy: str) -> None:
    """Set :func:`build_policy` for this process (one of :data:`BUILD_POLICIES`).

    Parameters
    ----------
    policy : str
        ``"background"`` or ``"now"``.
    """
    if policy not in BUILD_POLICIES:
        raise ValueError(f"build policy {policy!r}: allowed are {', '.join(BUILD_POLICIES)}")
    _POLICY[0] = policy


@contextlib.contextmanager
def policy_set(policy: str):
    """:func:`set_build_policy` for the block, the previous policy after it.

    Parameters
    ----------
    policy : str
        One of :data:`BUILD_POLICIES`.
    """
    old = build_policy()
    set_build_policy(policy)
    try:
        yield
    finally:
        set_build_policy(old)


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


def compile_once(cc: str, src: Path, lib: Path, level: str) -> float:
    """Compile ``src`` into ``lib`` at ``level`` unless it is there; wait for it.

    One process per library compiles it: the others wait on its lock file and then
    find the library. Returns this call's compile time, s (0 when it was found).

    Parameters
    ----------
    cc : str
        The C compiler.
    src, lib : Path
        The C source and the library to make.
    level : str
        The optimisation flag, e.g. ``"-O1"``.
    """
    lib = Path(lib)
    with open(lib.with_name(f".{lib.name}.lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            return 0.0 if lib.exists() else compile_now(cc, src, lib, level)
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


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
    # one background compile at a time per cache folder, at a lower priority
    queue = ""
    if shutil.which("flock"):
        queue += f"flock {q(str(lib.with_name('.background.lock')))} "
    if shutil.which("nice"):
        queue += "nice -n 10 "
    cmd = (f"{queue}{q(cc)} -shared -fPIC {level} {q(str(src))} -o {q(str(part))} -lm && "
           f"mv -f {q(str(part))} {q(str(lib))}; rm -f {q(str(part))} {q(str(marker))}")
    subprocess.Popen(["/bin/sh", "-c", cmd], stdin=subprocess.DEVNULL,
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                     start_new_session=True)
    return True
