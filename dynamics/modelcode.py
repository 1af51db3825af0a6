"""The simulator's model code compiled to C and cached, for fast warm simulations.

IDAS spends a simulation evaluating the DAE (about 1,200 times for the Fig. 11 run)
and its Jacobian (about 60 times); the result is then built from one evaluation of
every model output at every sample. Through CasADi's SX virtual machine one DAE
evaluation costs about 12 us; compiled C about a tenth of that. This module writes, for
one model structure and one input-program form, the integrator's DAE (the program
inlined, so p = (t0, q, model parameters)), its Jacobian and the model's output
function (:attr:`Model.dae`) as C, compiles them with the system C compiler
(:mod:`dynamics.codegen`) and loads them with ``casadi.external``. The compiled code
evaluates the same expressions in the same order as CasADi's virtual machine: a run
with it gives the same numbers, to the last bit, as one without (a test checks this).

Policy, chosen so that no interactive simulation waits for a compiler: on a cache miss
the source is generated (about 0.1 s) and an optimised (-O1) build is started in a
detached background process; the run goes on with the uncompiled model. Under the
build policy ``"now"`` (:func:`~atvsteer.dynamics.codegen.build_policy`: a batch of
runs, such as ``atvsteer reproduce``) the build is done at once and waited for. Every later call (in
this process or any other) finds the library and uses it. The outcome is reported in
``SimResult.stats["model_code"]``: "compiled", "uncompiled: compiling in the
background", "uncompiled: no C compiler", "uncompiled: off", "uncompiled: background
builds off" (:data:`~atvsteer.dynamics.codegen.BACKGROUND_ENV`) or, with
``method="radau"``, "uncompiled: the Radau integrator does not use it".

Scope: the IDAS integrator and the outputs at the samples. The Radau option and the
Newton polish of rows whose drivetrain residual is above tolerance (rare) run
uncompiled.
"""

from __future__ import annotations

import dataclasses
import inspect
from pathlib import Path

import casadi as ca

from .codegen import (
    OPT_LEVEL,
    background_builds,
    build_policy,
    cache_dir,
    compile_in_background,
    compile_once,
    find_compiler,
    function_key,
    library_path,
    write_source,
)

__all__ = ["ModelCode", "model_code", "dae_function", "dae_jacobian", "PREFIX", "COMPILED",
           "BUILDING", "NO_COMPILER", "OFF", "NO_BACKGROUND", "RADAU"]

#: File-name prefix of the simulator's libraries in the cache.
PREFIX = "sim"
#: Status strings of :func:`model_code` (``stats["model_code"]`` of a run).
COMPILED = "compiled"
BUILDING = "uncompiled: compiling in the background"
NO_COMPILER = "uncompiled: no C compiler"
OFF = "uncompiled: off"
NO_BACKGROUND = "uncompiled: background builds off ($ATVSTEER_BACKGROUND_BUILDS=0)"
RADAU = "uncompiled: the Radau integrator does not use it"


@dataclasses.dataclass
class ModelCode:
    """The simulator's compiled code for one model and program form, or why there is none.

    Attributes
    ----------
    status : str
        :data:`COMPILED`, :data:`BUILDING`, :data:`NO_COMPILER` or :data:`OFF`.
    key : str
        The cache key ("" when off or without a compiler).
    path : str
        The shared library (being built when ``status`` is :data:`BUILDING`).
    dae : casadi.Function or None
        ``simdae(t, x, z, p, u) -> (ode, alg, quad, zero)`` (CasADi's integrator DAE
        signature), with its Jacobian ``jac_simdae`` in the same library.
    outputs : casadi.Function or None
        The model's ``atv_dae(x, z, u, p) -> (xdot, alg, y, loads)``.
    """

    status: str
    key: str = ""
    path: str = ""
    dae: ca.Function | None = None
    outputs: ca.Function | None = None

    @property
    def loaded(self) -> bool:
        """Whether the compiled functions are there to use."""
        return self.dae is not None

    @property
    def ready(self) -> bool:
        """Whether a library being built has appeared in the cache since."""
        return self.status == BUILDING and Path(self.path).exists()


def dae_function(dae: dict) -> ca.Function:
    """The integrator DAE dict ``dae`` (x, z, p, t, ode, alg, quad; SX) as a named Function."""
    u = ca.SX.sym("u", 0)
    return ca.Function("simdae", [dae["t"], dae["x"], dae["z"], dae["p"], u],
                       [dae["ode"], dae["alg"], dae.get("quad", ca.SX(0, 1)), ca.SX(0, 1)],
                       ca.dyn_in(), ca.dyn_out())


def dae_jacobian(dae: dict) -> ca.Function:
    """The Jacobian ``jac_simdae`` of :func:`dae_function`, as ``casadi.external`` wants it.

    It holds the blocks IDAS's Newton iteration uses, those of (ode, alg) with respect
    to x and z, and they are IDAS's own (the ``jacF`` of the integrator CasADi builds
    from the same DAE), so that a run with the compiled code takes the same steps as one
    without and gives the same numbers to the last bit. Every other block (with respect
    to t, p and u, and of the quadratures) is declared structurally zero: no simulation
    uses them (IDAS runs forward, without sensitivities), and written out they were four
    fifths of the library's code and of its compile time (75,000 SX instructions against
    15,000 for the full-size articulated model with its objective quadratures). So the
    compiled code must not be differentiated with respect to t, p or u.
    """
    f = dae_function(dae)
    jac_idas = ca.integrator("jac_source", "idas", dae, 0.0, [1.0]).get_function("jacF")
    args = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    blocks = dict(zip(jac_idas.name_out(), jac_idas(*args), strict=True))
    names, jacs = [], []
    for io, oname in enumerate(f.name_out()):
        for ii, iname in enumerate(f.name_in()):
            name = f"jac_{oname}_{iname}"
            names.append(name)
            jacs.append(blocks[name] if name in blocks else
                        ca.SX(f.sparsity_out(io).numel(), f.sparsity_in(ii).numel()))
    nominal = [ca.SX.sym(f"out_{f.name_out(i)}", f.sparsity_out(i)) for i in range(f.n_out())]
    return ca.Function("jac_simdae", args + nominal, jacs,
                       [*f.name_in(), *(f"out_{n}" for n in f.name_out())], names)


def _functions(model, dae: dict) -> list[ca.Function]:
    return [dae_function(dae), dae_jacobian(dae), model.dae]


def model_code(model, dae: dict, *, enabled: bool = True,
               cache: Path | None = None) -> ModelCode:
    """The compiled simulator code of ``model`` with the program-inlined DAE ``dae``.

    Loaded from the cache when it is there (status :data:`COMPILED`); otherwise its
    source is generated and a background build started, or found under way
    (:data:`BUILDING`), or there is no C compiler (:data:`NO_COMPILER`), or ``enabled``
    is False (:data:`OFF`). Under the build policy ``"now"`` a missing library is
    compiled at once, waited for and loaded (:data:`COMPILED`).
    """
    if not enabled:
        return ModelCode(OFF)
    cc = find_compiler()
    if cc is None:
        return ModelCode(NO_COMPILER)
    recipe = inspect.getsource(_functions) + inspect.getsource(dae_jacobian)
    key = function_key([dae_function(dae), model.dae], recipe)
    folder = Path(cache) if cache is not None else cache_dir()
    lib = library_path(folder, PREFIX, key, OPT_LEVEL)
    if not lib.exists():
        now = build_policy() == "now"  # a batch of runs: compiled once, now, and used
        if not now and not background_builds():
            return ModelCode(NO_BACKGROUND, key)
        src = write_source(folder, PREFIX, key, _functions(model, dae))
        if not now:
            compile_in_background(cc, src, lib, OPT_LEVEL)
            return ModelCode(BUILDING, key, str(lib))
        compile_once(cc, src, lib, OPT_LEVEL)
    return ModelCode(COMPILED, key, str(lib), ca.external("simdae", str(lib)),
                     ca.external("atv_dae", str(lib)))
