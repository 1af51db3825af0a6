"""``atvsteer compare``: one task, every layout steered optimally, and the written report.

A comparison file is an optimize scenario without ``layout``, with a ``[compare]``
table:

```toml
preset = "full_size"
speed = 2.0
[path]
kind = "lane_change"
offset = 3.5
length = 30.0
[ocp]
objective = "slip"
intervals = 60
[compare]
layouts = ["articulated", "single", "coupled_free", "coupled_differential",
           "coupled_tracks"]          # the default: all of the paper's
equal_weight = false                  # true: every vehicle as heavy as the longest one
```

Each entry of ``layouts`` (see :data:`ocp.compare.VARIANTS`) becomes one scenario of
that layout (a coupled entry sets the rear unit's drive). ``[front]``, ``[terrain]`` and
``[smoothing]`` apply to every layout, ``[rear]`` and ``[joint]`` to the two-unit ones;
keys of ``[ocp]`` that belong to one kind of steering apply where they mean something
(``zeta_max``, ``rate_max`` articulated; ``eps_max``, ``eps_rate_max`` skid steering;
``hitch_max`` coupled). ``layouts`` may also name a chain of more units (``train``), whose
``[middle]`` and ``[joint2]`` tables apply to it alone.

``equal_weight = true`` compares vehicles of the same total weight (and so the same
payload): the listed vehicle with the most units keeps its units' masses, and every other
vehicle's total mass is made the same, shared equally among its units (their yaw
inertias by the rule of docs/model.md section 8 unless given; dimensions unchanged: an
assumption, a heavier unit of the same size).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from typing import Annotated, Literal

import pydantic
from pydantic import BaseModel, ConfigDict, Field

from atvsteer.dynamics.io import write_rows
from atvsteer.dynamics.structure import STRUCTURES
from atvsteer.ocp.compare import (
    ALL_VARIANTS,
    CLAIMED_WINNER,
    METRICS,
    SOIL_METRICS,
    VARIANTS,
    Comparison,
)

from .errors import ScenarioError, clean_loc, short_repr
from .loader import parse_scenario, read_toml, refuse_unread
from .ocp_run import OcpSpec, foreign_keys, problem_from_scenario
from .ocp_run import _fmt as _fmt_ocp
from .output import md_row, metric_cell

__all__ = ["CompareSpec", "CompareRun", "load_comparison", "run_comparison",
           "write_comparison", "COMPARE_COLUMNS"]

COMPARE_COLUMNS = ("layout", "kind", "status", "in_corridor", "max_dev_m", "objective",
                   *METRICS, "guess", "reason")
#: The columns of a comparison on soil: the soil metrics before guess and reason.
SOIL_COMPARE_COLUMNS = COMPARE_COLUMNS[:-2] + tuple(SOIL_METRICS) + COMPARE_COLUMNS[-2:]


class CompareSpec(BaseModel):
    """``[compare]``: the layouts to compare and whether every vehicle weighs the same.

    ``layouts`` are names of :data:`ocp.compare.ALL_VARIANTS`; ``equal_weight``: see the
    module docstring.
    """

    model_config = ConfigDict(extra="forbid")
    layouts: Annotated[list[Literal[tuple(ALL_VARIANTS)]],  # type: ignore[valid-type]
                       Field(min_length=1)] = list(VARIANTS)
    equal_weight: Annotated[bool, pydantic.Strict()] = False


def load_comparison(path, scenarios: dict | None = None, tables: dict | None = None):
    """Read a comparison file; return ({variant: Problem}, MultipleShooting, SolveOptions).

    ``scenarios``, if given, receives each variant's scenario as a plain dict (what a
    scenario file of that layout alone would hold: its ``scenario.json``). ``tables``,
    if given, replaces tables of the file (``{"terrain": {"preset": "snow"}}``), as if
    the file said so.

    Raises
    ------
    ScenarioError
        One line naming the offending key (nothing is solved before all are valid).
    """
    data = {**read_toml(path), **(tables or {})}
    src = str(path)
    if "layout" in data:
        raise ScenarioError(f"{src}: layout: a comparison sets the layout by "
                            "[compare] layouts; remove the key")
    try:
        spec = CompareSpec.model_validate(data.pop("compare", {}))
    except pydantic.ValidationError as err:
        e = err.errors()[0]
        key = ".".join(["compare", *clean_loc(e["loc"])])
        if e["type"] == "extra_forbidden":
            raise ScenarioError(f"{src}: {key}: unknown key (allowed: layouts, "
                                "equal_weight)") from None
        raise ScenarioError(f"{src}: {key}: {e['msg']}, got {short_repr(e.get('input'))}"
                            ) from None
    if len(set(spec.layouts)) != len(spec.layouts):
        raise ScenarioError(f"{src}: compare.layouts: a layout is listed twice")
    try:  # every [ocp] key is checked once, also those only some layouts use
        OcpSpec.model_validate(data.get("ocp") or {})
    except pydantic.ValidationError as err:
        raise ScenarioError(f"{src}: {_fmt_ocp(err, 'ocp', OcpSpec)}") from None
    if "baseline" in (data.get("ocp") or {}):
        raise ScenarioError(f"{src}: ocp.baseline: a comparison always runs the baseline "
                            "controller (its baseline rows); remove the key")
    if "drive" in data.get("rear", {}):
        raise ScenarioError(f"{src}: rear.drive: set by [compare] layouts (coupled_free, "
                            "coupled_differential, coupled_tracks)")
    problems, tr, os_ = {}, None, None
    chains = {n: STRUCTURES[ALL_VARIANTS[n][0]] for n in spec.layouts}
    longest = max(chains.values(), key=lambda st: len(st.units))
    # every unit and joint table a listed vehicle may have (the two-unit ones always)
    sections = {"rear", "joint"} | {sec for st in chains.values() for sec in _tables(st)}
    target = None
    if spec.equal_weight:
        for name, st in chains.items():
            for u in st.units:
                if st is not longest and "mass" in data.get(u, {}):
                    raise ScenarioError(f"{src}: {u}.mass: set by compare.equal_weight for "
                                        f"{name} (its units share the weight of "
                                        f"{longest.name}); remove one of them")
        ref = {**_only(data, longest, sections), "layout": longest.name}
        target = sum(parse_scenario(copy.deepcopy(ref), src).vehicle.unit(u).mass
                     for u in longest.units)
    for name in spec.layouts:
        layout, drive = ALL_VARIANTS[name]
        st = chains[name]
        # the tables of the units and joints it has ([rear] and [joint] go with the rear
        # unit, a train's [middle] and [joint2] with the train)
        d = copy.deepcopy(_only(data, st, sections))
        d["layout"] = layout
        if target is not None and st is not longest:
            for u in st.units:
                d.setdefault(u, {})["mass"] = target / len(st.units)
        if drive is not None:
            d.setdefault("rear", {})["drive"] = drive
        ocp = d.setdefault("ocp", {})
        for key in foreign_keys(layout, ocp):  # the keys of other kinds of steering
            ocp.pop(key, None)
        s = parse_scenario(d, src)
        refuse_unread(s, "compare")
        pr, tr, os_ = problem_from_scenario(s, check=False)
        problems[name] = pr
        if scenarios is not None:
            scenarios[name] = d
    return problems, tr, os_


def _tables(st) -> tuple[str, ...]:
    """The unit and joint tables of a vehicle of structure ``st``."""
    return (*st.units, *(j.name for j in st.joints))


def _only(data: dict, st, sections: set) -> dict:
    """``data`` without the tables of ``sections`` that structure ``st`` has not."""
    drop = sections - set(_tables(st))
    return {k: v for k, v in data.items() if k not in drop}


@dataclasses.dataclass
class CompareRun:
    """A comparison and what it was made of.

    Attributes
    ----------
    comparison : Comparison
    problems : dict
        Variant -> its Problem.
    scenarios : dict
        Variant -> its scenario as a plain dict (written as ``<variant>/scenario.json``).
    """

    comparison: Comparison
    problems: dict
    scenarios: dict


def run_comparison(path, progress=None, tables: dict | None = None) -> CompareRun:
    """``atvsteer compare``'s run: load the file and steer every layout.

    The command and ``reproduce`` call this and :func:`write_comparison`, so both write
    the same files. ``tables``: see :func:`load_comparison`.
    """
    from atvsteer.ocp.compare import compare

    scenarios: dict[str, dict] = {}
    problems, tr, options = load_comparison(path, scenarios, tables)
    return CompareRun(compare(problems, tr, options, progress=progress), problems, scenarios)


def _fmt(v, n=4):
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, str):
        return v
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.{n}g}"


def write_comparison(out, run: CompareRun, title: str) -> str:
    """Write a comparison into ``out``; return the table (``compare.md``).

    ``compare.csv``, ``compare.md``, the four figures (paths in the corridor, steering
    inputs, front-unit sprocket forces F/G, slip power per unit weight; every optimum
    re-simulated, a failed one dotted) and, per solved layout, a folder
    ``<layout>/`` with the optimiser's nodes and the baseline run in ``atvsteer
    optimize``'s schema (``solution.csv``, ``baseline.csv``) and the layout's scenario
    (``scenario.json``), so that ``atvsteer replay <out>/<layout>`` plays its optimum
    back (the re-simulation, to the last digits). No per-layout ``summary.json`` (its
    wall times would make every rerun's files differ; the command's ``summary.json``
    holds every layout's) and no ``resim.csv`` (replay makes it; it would double the
    size of a comparison's files).
    """
    comparison, problems = run.comparison, run.problems
    from atvsteer.ocp.plots import (
        plot_compare_controls,
        plot_compare_forces,
        plot_compare_paths,
        plot_compare_slip,
    )

    from .output import save_figure

    rows = comparison.rows
    soil = any(m in comparison.metrics for m in SOIL_METRICS)
    write_rows(out / "compare.csv", rows, SOIL_COMPARE_COLUMNS if soil else COMPARE_COLUMNS)
    any_pr = next(iter(problems.values()))
    table = _markdown(comparison, problems, title)
    (out / "compare.md").write_text(table)
    res = comparison.results
    save_figure(plot_compare_paths(res, any_pr.path, any_pr.tolerance, f"{title}: paths"),
                out / "compare_paths.png")
    save_figure(plot_compare_controls(res, f"{title}: steering"), out / "compare_controls.png")
    save_figure(plot_compare_forces(res, f"{title}: front sprocket forces"),
                out / "compare_forces.png")
    weights = {n: pr.vehicle.total_weight for n, pr in problems.items()}
    save_figure(plot_compare_slip(res, weights, f"{title}: slip power"),
                out / "compare_slip.png")
    for name, r in res.items():
        folder = out / name
        folder.mkdir(exist_ok=True)
        r.save(folder, summary=False, nlp=False, resim=False)
        (folder / "scenario.json").write_text(json.dumps(run.scenarios[name], indent=2) + "\n")
    return table


def _weights(problems) -> list[str]:
    """A line on the vehicles' total weights and their units' masses.

    Where a vehicle has more than two units (a train) or vehicles of different numbers of
    units weigh the same (``equal_weight``); nothing otherwise (the paper's comparisons,
    whose single unit is the articulated vehicle's front unit).
    """
    w = {n: pr.vehicle.total_weight for n, pr in problems.items()}
    counts = {len(pr.vehicle.units) for pr in problems.values()}
    if max(counts) <= 2 and not (len(set(w.values())) == 1 and len(counts) > 1):
        return []
    parts = [f"{n} {w[n] / 1e3:.4g} kN (units of "
             + " + ".join(f"{pr.vehicle.unit(u).mass:.5g}" for u in pr.vehicle.units)
             + " kg)" for n, pr in problems.items()]
    return ["Total weight G of each vehicle: " + "; ".join(parts) + ".", ""]


def _ground_line(ground) -> list[str]:
    """The ground's geometry in words (none on level ground: the text as it was)."""
    if ground.is_level:
        return []
    if ground.kind == "plane":
        return [f"Ground: a plane of grade {ground.grade:.4g} deg (its X axis rising) and "
                f"cross slope {ground.cross_slope:.4g} deg (its Y axis rising); "
                "docs/model.md section 4a.", ""]
    what = [f.kind for f in ground.features] + (
        [f"the height map {ground.grid.source}"] if ground.grid is not None else [])
    return [f"Ground: a height map ({', '.join(what)}); docs/model.md section 4a.", ""]


def _markdown(comparison, problems, title) -> str:
    pr = next(iter(problems.values()))
    metrics = comparison.metrics
    head = ["layout", "kind", "status", "in corridor", *[metrics[m][0] for m in metrics],
            "reason"]
    L = [f"# {title}", "",
         f"Path: {pr.path.description.get('kind', 'path')} of {pr.path.length:.4g} m, "
         f"speed {pr.speed:g} m/s, corridor +-{pr.tolerance:g} m, objective "
         f"{pr.objective_name}. Every layout steered optimally (re-simulated) and by its "
         "baseline controller (pure pursuit). Metrics per unit weight (G the vehicle's "
         "total weight, L the front unit's contact length); a row that is not `ok`, or "
         "that left the corridor, wins nothing.", "",
         *_ground_line(pr.vehicle.ground),
         *_weights(problems),
         md_row(head),
         "|" + "---|" * len(head)]
    for r in comparison.rows:
        fixed = comparison.fixed.get(r["layout"], {})
        L.append(md_row([r["layout"], r["kind"], r["status"], _fmt(r["in_corridor"])]
                        + [metric_cell(r[m], m in fixed) for m in metrics]
                        + [r["reason"] or ""]))
    win, skip = comparison.winners(), comparison.excluded()
    L += ["", "Winner per metric (optimal rows that are `ok` and inside the corridor):", ""]
    for m, (desc, better) in metrics.items():
        if m in skip:
            L.append(f"- {desc}: not counted, {skip[m]}")
        else:
            L.append(f"- {desc} ({better} is better): {win.get(m, 'none')}")
    art = [r for r in comparison.rows if r["layout"] == CLAIMED_WINNER and r["kind"] == "optimal"]
    if art and art[0]["status"] == "ok":
        counted = len(metrics) - len(skip)
        wins = [metrics[m][0] for m, who in win.items() if who == CLAIMED_WINNER]
        L += ["", "Does the articulated vehicle still win when every layout is steered "
              "optimally? " + (f"It wins on {len(wins)} of the {counted} metrics counted: "
                               + "; ".join(wins) + "." if wins else "It wins on none of the "
                               f"{counted} metrics counted.")]
    return "\n".join(L) + "\n"
