"""Property: every documented key changes the output, or is refused in one line.

The keys are those of ``docs/guide/scenarios.md``: the fields of every table the loaders
validate (the tables there are read from the same schemas, :func:`documented_keys`).
For each key, on a base scenario of the command that reads it, Hypothesis draws a
valid value other than the base's, in the range where the key can act (a cap below
what the run needs, a joint stop the run reaches), writes the scenario and runs the
command in-process. The property: the run is refused with exit 2 and exactly one line,
or its results differ from the base run's (its tables; not ``summary.json``, which echoes
the settings, nor the figures, drawn from the tables). A key accepted where it does
nothing fails. Some keys are drawn on several bases: once where they act,
once where they cannot and must be refused (``torque_split`` with a locked drivetrain,
``integrator.step`` under IDAS, ...).

Exempt, because they only label a run: :data:`LABELS`; because they change how, not what,
is computed: :data:`HOW`. The keys of the commands that
solve optimal control problems (optimize, compare, linearize, track, mpc, study) run
with ``--runslow``; the simulate and steady keys in the default run.
"""

import dataclasses
import importlib
import json
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from atvsteer.scenarios.cli import main

#: Keys that only label a run (exempt).
LABELS = {"name", "description"}
#: Keys that change how a result is computed, not the result (exempt, with the reason).
HOW = {"ocp.compile": "the compiled derivative code evaluates the same expressions in the "
                      "same order (tests/test_compiled.py): the same numbers, faster; "
                      "summary.json's stage_code says which ran"}

#: The tables of docs/guide/scenarios.md: (table prefix, "module:class").
SCHEMAS = [("", "loader:Document"), ("steering", "loader:Steering"),
           ("sweep", "loader:Sweep"), ("integrator", "loader:Integrator"),
           ("drivetrain", "loader:Drivetrain"), ("path", "ocp_run:PathSpec"),
           ("path.segments", "ocp_run:Segment"), ("ocp", "ocp_run:OcpSpec"),
           ("compare", "compare_run:CompareSpec"), ("linearize", "linearize_run:LinearizeSpec"),
           ("track", "track_run:TrackSpec"), ("track.weights", "track_run:_Weights"),
           ("robustness", "track_run:RobustnessSpec"), ("mpc", "mpc_spec:MpcSpec"),
           ("disturbance", "mpc_spec:DisturbanceSpec"), ("study", "study_run:StudySpec"),
           ("study.design", "study_run:_DesignSpec"), ("ground", "loader:GroundSpec"),
           ("estimator", "mpc_spec:EstimatorSpec")]
#: The vehicle tables: (table, parameter dataclass).
SECTIONS = [("front", "UnitParams"), ("rear", "UnitParams"), ("joint", "JointParams"),
            ("terrain", "TerrainParams"), ("smoothing", "SmoothingParams")]


def documented_keys() -> set[str]:
    """Every key of the schemas the documentation lists (``table.key``)."""
    from atvsteer.dynamics import params

    keys = set()
    for prefix, target in SCHEMAS:
        mod, cls = target.split(":")
        model = getattr(importlib.import_module(f"atvsteer.scenarios.{mod}"), cls)
        keys |= {f"{prefix}.{k}" if prefix else k for k in model.model_fields}
    for table, cls in SECTIONS:
        keys |= {f"{table}.{f.name}" for f in dataclasses.fields(getattr(params, cls))}
    return keys | {"terrain.preset"}


# --- base scenarios ----------------------------------------------------------------------

HEAD = 'layout = "articulated"\npreset = "scale_model"\nspeed = 0.2\n'
SIM = HEAD + "duration = 2.0\nsample_dt = 0.1\n[steering]\nrate = 20.0\n"
COUPLED_SIM = HEAD.replace("articulated", "coupled") + (
    "duration = 2.0\nsample_dt = 0.1\n[steering]\nratio = 1.2\nrise_time = 1.0\n")
SHORT = ('[path]\nkind = "lane_change"\noffset = 0.1\nlength = 2.0\n'
         "[ocp]\nintervals = 12\n")
STUDY_BASE = HEAD + SHORT

BASES = {
    "sim": ("simulate", SIM),
    "sim_coupled": ("simulate", COUPLED_SIM),
    "sim_radau": ("simulate", SIM + '[integrator]\nmethod = "radau"\nstep = 0.01\n'),
    "sim_split": ("simulate", SIM + '[drivetrain]\ninter_unit = "split"\n'),
    "sim_soil": ("simulate", SIM + '[terrain]\npreset = "snow"\n'),
    "steady": ("steady", HEAD + "[sweep]\nzeta = [5.0, 10.0]\n"),
    "opt": ("optimize", HEAD + SHORT),
    "opt_nobase": ("optimize", HEAD + SHORT + "baseline = false\n"),
    "opt_freebias": ("optimize", HEAD + SHORT + "free_bias = true\n"),
    "opt_freespeed": ("optimize", HEAD + SHORT + "free_speed = true\n"),
    "opt_single": ("optimize", HEAD.replace("articulated", "single") + SHORT),
    "opt_coupled": ("optimize", HEAD.replace("articulated", "coupled") + SHORT),
    "opt_arc": ("optimize", HEAD + '[path]\nkind = "arc"\nradius = 3.0\nangle = 30.0\n'
                "[ocp]\nintervals = 12\n"),
    "opt_segments": ("optimize", HEAD + '[path]\nkind = "segments"\nsegments = [{kind = '
                     '"straight", length = 1.0}, {kind = "arc", radius = 3.0, angle = 20.0}]\n'
                     "[ocp]\nintervals = 12\n"),
    "opt_waypoints": ("optimize", HEAD + '[path]\nkind = "waypoints"\npoints = [[0.0, 0.0], '
                      "[1.0, 0.0], [2.0, 0.1], [3.0, 0.3]]\n[ocp]\nintervals = 12\n"),
    "compare": ("compare", 'preset = "scale_model"\nspeed = 0.2\n' + SHORT
                + '[compare]\nlayouts = ["articulated", "single"]\n'),
    "lin": ("linearize", HEAD + "[linearize]\nspeeds = [0.2]\nsteer = [0.0]\n"),
    "track": ("track", HEAD + SHORT + "[track]\nmargin = 0.05\n[track.truth]\n"
              '"terrain.mu0" = 0.7\n[robustness]\nsamples = 2\n[robustness.vary]\n'
              '"terrain.mu0" = { uniform = [0.9, 1.1] }\n'),
    "mpc": ("mpc", HEAD + SHORT + '[mpc]\nmode = "rti"\n'),
    "mpc_converged": ("mpc", HEAD + SHORT + '[mpc]\nmode = "converged"\n'),
    "mpc_est": ("mpc", HEAD + SHORT + '[mpc]\nmode = "rti"\n[estimator]\nkind = "ekf"\n'),
    "mpc_mhe": ("mpc", HEAD + SHORT + '[mpc]\nmode = "rti"\n[estimator]\nkind = "mhe"\n'
                "horizon = 3\n"),
    "study": ("study", None),
}


def _base_text(base: str) -> str:
    return BASES[base][1]


def _set(data: dict, key: str, value) -> dict:
    """``data`` with ``key`` (dotted, table by table) set to ``value``."""
    data = json.loads(json.dumps(data))
    parts = key.split(".")
    node = data
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value
    return data


def _toml(data: dict) -> str:
    """A TOML text of plain data (tables, arrays, numbers, strings, booleans)."""
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{json.dumps(k)} = {val(x)}" for k, x in v.items()) + "}"
        raise TypeError(v)

    lines, tables = [], []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((k, v))
        else:
            lines.append(f"{json.dumps(k)} = {val(v)}")
    for k, v in tables:
        lines.append(f"[{json.dumps(k)}]")
        lines += [f"{json.dumps(kk)} = {val(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def _output(folder: Path) -> dict:
    """The results a run wrote: its tables (not summary.json, which echoes settings, nor
    the figures, which are drawn from the tables and here not rendered)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if not p.is_file() or p.name.startswith(".") or p.name in ("timing.csv",):
            continue
        if p.suffix in (".csv", ".md", ".txt", ".parquet"):
            out[str(p.relative_to(folder))] = p.read_bytes()
    return out


@pytest.fixture(autouse=True)
def _no_rendering(monkeypatch):
    """Figures are made but not rendered (the time of these runs is in their PNG files)."""
    from matplotlib.figure import Figure

    monkeypatch.setattr(Figure, "savefig", lambda self, path, **kw: Path(path).write_bytes(
        b""))


def _run(tmp: Path, base: str, data: dict | None):
    """Run the base's command on ``data`` (None: the base); (status, stderr, output)."""
    command, text = BASES[base]
    tmp.mkdir(parents=True, exist_ok=True)
    if command == "study":
        (tmp / "base.toml").write_text(STUDY_BASE)
        (tmp / "other.toml").write_text(STUDY_BASE.replace("offset = 0.1", "offset = 0.05"))
        src = tmp / "study.toml"
        src.write_text(_toml(data if data is not None else STUDY))
    else:
        src = tmp / "s.toml"
        src.write_text(_toml(data) if data is not None else text)
    out = tmp / "out"
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main([command, str(src), "--out", str(out), "--quiet"])
    lines = [ln for ln in err.getvalue().splitlines() if ln.strip()
             and not ln.startswith("warning:")]
    return code, lines, (_output(out) if out.exists() else {})


STUDY = {"base": "base.toml", "design": {"kind": "list",
                                         "variables": {"front.bias": [0.0, 0.01]}}}

_BASE_OUT: dict = {}


def _base_output(tmp_factory, base: str) -> dict:
    if base not in _BASE_OUT:
        code, err, out = _run(tmp_factory.mktemp(f"base_{base}"), base, None)
        assert code == 0, (base, err)
        _BASE_OUT[base] = out
    return _BASE_OUT[base]


def _base_data(base: str) -> dict:
    if BASES[base][0] == "study":
        return json.loads(json.dumps(STUDY))
    return tomllib.loads(_base_text(base))


# --- the keys, their bases and the values drawn -----------------------------------------

F = st.floats
N = st.integers
C = st.sampled_from


def tables(**kw):
    return st.fixed_dictionaries(kw)


#: (key, base, values). The values are valid for the key's own check; where the key
#: cannot act on the base, a refusal is the expected outcome.
CASES = [
    # the top level and [steering] (simulate)
    ("layout", "sim", C(["coupled", "single"])),
    ("preset", "sim", C(["full_size"])),
    ("speed", "sim", F(0.05, 0.19)),
    ("duration", "sim", C([1.0, 3.0])),
    ("sample_dt", "sim", C([0.05, 0.2])),
    ("steering", "steady", st.just({"rate": 3.6})),
    ("sweep", "sim", st.just({"zeta": [5.0]})),
    ("path", "sim", st.just({"kind": "straight", "length": 2.0})),
    ("ocp", "sim", st.just({"intervals": 10})),
    ("design", "opt_nobase", st.just({"front.bias": [-0.05, 0.05]})),
    ("linearize", "sim", st.just({"speeds": [0.2]})),
    ("track", "sim", st.just({"margin": 0.05})),
    ("robustness", "sim", st.just({"samples": 2})),
    ("mpc", "sim", st.just({"mode": "rti"})),
    ("disturbance", "sim", st.just({"seed": 1})),
    ("initial", "sim", st.just({"vx": 0.1})),
    ("front", "sim", st.just({"mass": 60.0})),
    ("rear", "sim", st.just({"mass": 60.0})),
    ("joint", "sim", st.just({"height": 0.1})),
    ("terrain", "sim", st.just({"mu0": 0.6})),
    ("smoothing", "sim", st.just({"v_min": 0.1})),
    ("integrator", "sim", st.just({"rtol": 1e-8})),
    ("drivetrain", "sim", st.just({"inter_unit": "split"})),
    ("steering.rate", "sim", F(2.0, 30.0)),
    ("steering.hold", "sim", F(5.0, 60.0)),  # beyond 40 deg the 2 s run never holds
    ("steering.ratio", "sim", F(1.05, 1.5)),
    ("steering.rise_time", "sim", F(0.1, 3.0)),
    ("steering.ratio", "sim_coupled", F(1.05, 1.5)),
    ("steering.rise_time", "sim_coupled", F(0.1, 3.0)),
    ("steering.rate", "sim_coupled", F(2.0, 30.0)),
    ("steering.hold", "sim_coupled", F(5.0, 30.0)),
    ("integrator.method", "sim", C(["radau"])),
    ("integrator.rtol", "sim", F(1e-12, 1e-6)),
    ("integrator.atol", "sim", F(1e-14, 1e-8)),
    ("integrator.step", "sim", F(0.001, 0.05)),
    ("integrator.step", "sim_radau", F(0.002, 0.05)),
    ("integrator.rtol", "sim_radau", F(1e-12, 1e-6)),
    ("integrator.atol", "sim_radau", F(1e-14, 1e-8)),
    ("integrator.method", "sim_radau", C(["idas"])),
    ("drivetrain.inter_unit", "sim", C(["split"])),
    ("drivetrain.torque_split", "sim", F(0.2, 0.8)),
    ("drivetrain.torque_split", "sim_split", F(0.2, 0.45)),
    ("initial.X", "sim", F(0.5, 5.0)),
    ("initial.Y", "sim", F(0.5, 5.0)),
    ("initial.theta", "sim", F(0.1, 3.0)),
    ("initial.vx", "sim", F(0.0, 0.15)),
    ("initial.vy", "sim", F(0.01, 0.05)),
    ("initial.r", "sim", F(0.01, 0.2)),
    ("initial.zeta", "sim", F(0.05, 0.5)),
    ("initial.zeta_rate", "sim", F(0.01, 0.2)),
    # the vehicle (simulate)
    *[(f"{u}.{k}", "sim", s) for u in ("front", "rear") for k, s in (
        ("contact_length", F(0.3, 0.42)), ("tread", F(0.2, 0.28)), ("mass", F(30.0, 50.0)),
        ("cg_height", F(0.05, 0.1)), ("road_wheels", N(3, 4)), ("yaw_inertia", F(1.0, 3.0)),
        ("internal_friction", F(0.5, 5.0)), ("drive", C(["tracks", "free"])),
        ("bias", F(0.01, 0.05)), ("track_width", F(0.05, 0.09)))],
    ("front.track_width", "sim_soil", F(0.05, 0.09)),
    ("rear.track_width", "sim_soil", F(0.05, 0.09)),
    ("joint.front_to_joint", "sim", F(0.3, 0.5)),
    ("joint.joint_to_rear", "sim", F(0.3, 0.5)),
    ("joint.height", "sim", F(0.02, 0.07)),
    ("joint.servo_time_constant", "sim", F(0.1, 0.3)),
    ("joint.articulation_limit", "sim", F(0.2, 0.6)),  # the run reaches 40 deg (0.70 rad)
    ("terrain.preset", "sim", C(["dry_sand", "snow"])),
    ("terrain.mu0", "sim", F(0.3, 0.75)),
    ("terrain.slip_constant", "sim", F(5.0, 12.0)),
    ("terrain.rolling_resistance", "sim", F(0.05, 0.1)),
    ("terrain.gravity", "sim", F(5.0, 9.0)),
    ("terrain.model", "sim", C(["soil"])),
    *[(f"terrain.{k}", b, s) for b in ("sim", "sim_soil") for k, s in (
        ("cohesion", F(100.0, 900.0)), ("friction_angle", F(10.0, 18.0)),
        ("shear_modulus", F(0.005, 0.03)), ("k_c", F(1e3, 4e3)), ("k_phi", F(5e4, 1.5e5)),
        ("sinkage_exponent", F(0.6, 1.4)), ("slip_sinkage", F(0.0, 0.9)))],
    ("terrain.mu0", "sim_soil", F(0.3, 0.75)),
    ("smoothing.slip_eps", "sim", F(1e-4, 5e-4)),
    ("smoothing.v_min", "sim", F(0.06, 0.2)),
    ("smoothing.v_resist", "sim", F(0.06, 0.2)),
    # the ground (simulate): a plane, a height map file, analytic features
    ("ground", "sim", st.just({"cross_slope": 8.0})),
    ("ground.grade", "sim", F(2.0, 10.0)),
    ("ground.cross_slope", "sim", F(-10.0, -2.0)),
    ("ground.map", "sim", st.just(str(Path(__file__).parents[1] / "examples" / "data"
                                      / "rolling_field.csv"))),
    ("ground.features", "sim", st.just([{"kind": "hummock", "height": 0.05, "radius": 0.5,
                                         "x": 0.2, "y": 0.0}])),
    # steady
    ("sweep.zeta", "steady", st.lists(F(1.0, 40.0), min_size=1, max_size=3)),
    ("sweep.eps", "steady", st.lists(F(1.05, 2.0), min_size=1, max_size=2)),
    ("duration", "steady", C([2.0])),
    ("initial", "steady", st.just({"vx": 0.1})),
]

#: The keys of the commands that solve optimal control problems (``--runslow``).
SLOW_CASES = [
    ("path.kind", "opt", C(["straight"])),
    ("path.length", "opt", F(1.5, 3.0)),
    ("path.offset", "opt", F(0.02, 0.08)),
    ("path.radius", "opt", F(1.0, 5.0)),
    ("path.angle", "opt", F(10.0, 60.0)),
    ("path.direction", "opt", C(["right"])),
    ("path.lead_in", "opt", F(0.2, 1.0)),
    ("path.lead_out", "opt", F(0.2, 1.0)),
    ("path.transition", "opt", F(0.2, 1.0)),
    ("path.segments", "opt", st.just([{"kind": "straight", "length": 2.0}])),
    ("path.points", "opt", st.just([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])),
    ("path.smoothing", "opt", F(0.01, 1.0)),
    ("path.radius", "opt_arc", F(2.0, 5.0)),
    ("path.angle", "opt_arc", F(10.0, 25.0)),
    ("path.direction", "opt_arc", C(["right"])),
    ("path.lead_in", "opt_arc", F(0.2, 1.0)),
    ("path.lead_out", "opt_arc", F(0.2, 1.0)),
    ("path.transition", "opt_arc", F(0.2, 1.0)),
    ("path.offset", "opt_arc", F(0.02, 0.08)),
    ("path.length", "opt_arc", F(1.5, 3.0)),
    ("path.segments", "opt_segments", st.just([{"kind": "clothoid", "length": 1.0,
                                               "k0": 0.0, "k1": 0.2}])),
    ("path.smoothing", "opt_waypoints", F(0.01, 1.0)),
    *[(f"path.segments.{k}", "opt_segments", s) for k, s in (
        ("length", F(0.5, 2.0)), ("radius", F(1.0, 4.0)), ("angle", F(5.0, 30.0)),
        ("k0", F(0.01, 0.2)), ("k1", F(0.01, 0.2)), ("kind", C(["clothoid"])))],
    ("ocp.objective", "opt", C(["torque", "steering", "energy"])),
    ("ocp.tolerance", "opt", F(0.01, 0.015)),
    ("ocp.zeta_max", "opt", F(1.0, 2.0)),
    ("ocp.rate_max", "opt", F(0.3, 1.0)),
    ("ocp.free_bias", "opt", C([True])),
    ("ocp.bias_max", "opt", F(0.05, 0.15)),
    ("ocp.free_speed", "opt", C([True])),
    ("ocp.bias_max", "opt_freebias", F(0.0005, 0.002)),
    ("ocp.speed_min", "opt_freespeed", F(0.196, 0.199)),
    ("ocp.speed_max", "opt_freespeed", F(0.201, 0.204)),
    ("ocp.baseline", "compare", C([False, True])),
    ("ocp.speed_min", "opt", F(0.12, 0.18)),
    ("ocp.speed_max", "opt", F(0.22, 0.28)),
    ("ocp.regularization", "opt", F(1e-2, 1.0)),
    ("ocp.intervals", "opt", N(8, 11)),
    ("ocp.substeps", "opt", N(2, 3)),
    ("ocp.solver", "opt", C(["fatrop"])),
    ("ocp.terminal", "opt", C(["on_path"])),
    ("ocp.eps_max", "opt", F(1.2, 2.5)),
    ("ocp.eps_rate_max", "opt", F(0.05, 0.3)),
    ("ocp.hitch_max", "opt", F(5.0, 40.0)),
    ("ocp.eps_max", "opt_single", F(1.01, 1.05)),
    ("ocp.eps_rate_max", "opt_single", F(0.005, 0.02)),
    ("ocp.hitch_max", "opt_coupled", F(0.2, 1.0)),
    ("ocp.max_iter", "opt", N(1, 3)),
    ("ocp.max_wall_time", "opt", F(0.001, 0.01)),
    ("ocp.lookahead", "opt", F(0.1, 0.5)),
    ("ocp.gain", "opt", F(2.0, 20.0)),
    ("ocp.lookahead", "opt_nobase", F(0.1, 0.5)),
    ("ocp.gain", "opt_nobase", F(2.0, 20.0)),
    ("ocp.baseline", "opt", C([False])),
    ("ocp.joints", "opt", st.just({"joint": {"rate_max": 1.0}})),
    ("ocp.patches", "opt", st.just([{"start": 0.5, "end": 1.5, "terrain.mu0": 0.4}])),
    ("ocp.max_load_transfer", "opt", F(0.02, 0.1)),
    ("compare.layouts", "compare", C([["articulated", "coupled_free"], ["single"]])),
    ("compare.equal_weight", "compare", C([True])),
    ("linearize.speeds", "lin", st.lists(F(0.1, 0.5), min_size=1, max_size=2)),
    ("linearize.steer", "lin", st.lists(F(1.0, 20.0), min_size=1, max_size=2)),
    ("linearize.step", "lin", F(1e-4, 5e-4)),
    ("linearize.step_duration", "lin", F(1.0, 4.0)),
    ("linearize.omega", "lin", st.just([0.1, 10.0])),
    ("track.margin", "track", F(0.1, 0.3)),
    ("track.dt", "track", F(0.1, 0.2)),
    ("track.truth", "track", st.just({"terrain.mu0": 0.5})),
    ("track.weights", "track", st.just({"e_y": 5.0})),
    *[(f"track.weights.{k}", "track", F(2.0, 20.0)) for k in (
        "e_y", "e_psi", "motion", "control")],
    ("robustness.samples", "track", N(3, 4)),
    ("robustness.seed", "track", N(1, 100)),
    ("robustness.vary", "track", st.just({"terrain.mu0": {"uniform": [0.5, 0.9]}})),
    ("mpc", "track", st.just({"mode": "rti"})),
    ("disturbance", "track", st.just({"noise": {"e_y": 0.002}})),
    ("mpc.mode", "mpc", C(["converged"])),
    ("mpc.sample", "mpc", F(0.2, 0.5)),
    ("mpc.intervals", "mpc", N(8, 20)),
    ("mpc.horizon", "mpc", F(0.5, 1.5)),
    ("mpc.max_iter", "mpc_converged", N(1, 2)),
    ("mpc.tol", "mpc_converged", F(1e-3, 1e-2)),
    ("mpc.qp", "mpc_converged", C(["osqp"])),
    ("mpc.margin", "mpc", F(0.2, 0.5)),
    ("mpc.corridor_weight", "mpc", F(1.0, 10.0)),
    ("mpc.qp", "mpc", C(["osqp"])),
    ("mpc.measurement_gain", "mpc", F(0.1, 0.9)),
    ("disturbance.seed", "mpc", N(1, 100)),
    ("disturbance.noise", "mpc", st.just({"e_y": 0.003})),
    ("disturbance.patches", "mpc", st.just([{"start": 0.5, "end": 1.5,
                                             "terrain.mu0": 0.4}])),
    ("track", "mpc", st.just({"truth": {"terrain.mu0": 0.5}})),
    ("track.margin", "mpc", F(0.1, 0.3)),
    ("estimator", "mpc", st.just({"kind": "ekf"})),
    ("estimator", "track", st.just({"kind": "ekf"})),
    ("estimator.kind", "mpc_est", C(["mhe"])),
    ("estimator.parameters", "mpc_est", st.just(["terrain.mu0", "front.mass"])),
    ("estimator.noise", "mpc_est", st.just({"vx": 0.002})),
    ("estimator.process", "mpc_est", st.just({"vx": 0.01})),
    ("estimator.prior_share", "mpc_est", F(0.05, 0.2)),
    ("estimator.walk_share", "mpc_est", F(0.5, 2.0)),
    ("estimator.walk", "mpc_est", st.just({"terrain.mu0": 1.0})),
    ("estimator.elements", "mpc_est", N(2, 3)),
    ("estimator.horizon", "mpc_est", N(4, 6)),
    ("estimator.horizon", "mpc_mhe", N(4, 6)),
    ("estimator.iterations", "mpc_mhe", N(2, 3)),
    ("estimator.qp", "mpc_mhe", C(["osqp"])),
    ("disturbance.noise", "mpc_est", st.just({"track_force": 0.5})),
    ("study.base", "study", st.just("other.toml")),
    ("study.command", "study", C(["simulate", "steady"])),
    ("study.metrics", "study", st.just(["slip_energy_J"])),
    ("study.pareto", "study", st.just(["slip_energy_J", "optimal.peak_FG"])),
    ("study.warm_start", "study", C([True])),
    ("study.design", "study", st.just({"kind": "list",
                                       "variables": {"front.bias": [0.0, 0.02]}})),
    ("study.design.kind", "study", C(["grid", "lhs"])),
    ("study.design.samples", "study", N(2, 3)),
    ("study.design.seed", "study", N(1, 100)),
    ("study.design.variables", "study", st.just({"rear.bias": [0.0, 0.01]})),
]


def _key_in_data(key: str, base: str) -> str:
    """Where the key sits in the base's data (a study's own keys are top-level)."""
    if key.startswith("study."):
        return key.removeprefix("study.")
    return key


def _apply(base: str, key: str, value) -> dict:
    data = _base_data(base)
    if key.startswith("path.segments.") and BASES[base][0] == "optimize":
        seg = json.loads(json.dumps(data["path"]["segments"]))
        seg[-1][key.rsplit(".", 1)[1]] = value
        return _set(data, "path.segments", seg)
    if key == "study.base":
        return _set(data, "base", value)
    return _set(data, _key_in_data(key, base), value)


def _check(tmp_factory, key: str, base: str, value) -> None:
    data = _apply(base, key, value)
    if data == _base_data(base):
        return  # the base's own value: nothing to test
    code, err, out = _run(tmp_factory.mktemp("key"), base, data)
    if code == 2:  # refused: one line (which key it names is the hostile tests' matter)
        assert len(err) == 1 and err[0].startswith("error: "), (key, err)
        assert "internal error" not in err[0], (key, err)
        return
    assert code in (0, 1), (key, value, code, err)
    assert out != _base_output(tmp_factory, base), (f"{key} = {value!r} on {base}: "
                                                   "accepted and the output is the same")


def _ids(cases):
    return [f"{k}@{b}" for k, b, _ in cases]


@pytest.mark.parametrize("key,base,values", CASES, ids=_ids(CASES))
def test_a_key_changes_the_output_or_is_refused(tmp_path_factory, key, base, values):
    @settings(max_examples=1, deadline=None, database=None, phases=[Phase.generate],
              derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                       HealthCheck.too_slow])
    @given(values)
    def prop(value):
        _check(tmp_path_factory, key, base, value)

    prop()


@pytest.mark.slow
@pytest.mark.parametrize("key,base,values", SLOW_CASES, ids=_ids(SLOW_CASES))
def test_a_solver_key_changes_the_output_or_is_refused(tmp_path_factory, key, base, values):
    @settings(max_examples=1, deadline=None, database=None, phases=[Phase.generate],
              derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                       HealthCheck.too_slow])
    @given(values)
    def prop(value):
        _check(tmp_path_factory, key, base, value)

    prop()


def test_every_documented_key_is_drawn():
    drawn = {k for k, _, _ in CASES + SLOW_CASES}
    missing = documented_keys() - drawn - LABELS - set(HOW)
    assert not missing, sorted(missing)
