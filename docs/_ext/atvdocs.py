"""Sphinx glue of the atvsteer documentation (local extension, not installed).

- ``scenario-keys``: a table of every key of a scenario table, read from its pydantic
  model (type, default, allowed values), so that the key reference cannot go stale;
- the API pages (``api/<room>.rst``) written from each room's ``__all__`` at build time,
  and a check that every public name has a docstring (or a ``#:`` comment, for data);
- references in docstrings that name a module of the package without the ``atvsteer.``
  prefix (``:func:`ocp.solver.solve```) are resolved with it; a reference to an object
  that exists in the package but is not in the API reference (a module-level helper)
  is written as code, not as a link; any other unresolved reference stays a warning,
  which the build turns into an error;
- ``docs/model.md`` is written in GitHub's math markup (``$`x`$``), which MyST reads
  as ``$x$`` after the substitution here (the file itself is unchanged);
- the gallery's image scraper: what an example wrote (the paths it returns, PNG and GIF)
  and any matplotlib figure left in its namespace.
"""

from __future__ import annotations

import importlib
import inspect
import re
import shutil
import types
import typing
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import Directive, directives
from sphinx.application import Sphinx
from sphinx.pycode import ModuleAnalyzer
from sphinx.util import logging

logger = logging.getLogger(__name__)

#: The rooms of the API reference: module -> page title.
ROOMS = {
    "atvsteer": "atvsteer: the top-level API",
    "atvsteer.dynamics": "atvsteer.dynamics: the model, simulation, steady turns, response",
    "atvsteer.ocp": "atvsteer.ocp: optimal steering, comparisons, mission design",
    "atvsteer.closedloop": "atvsteer.closedloop: tracking, MPC, robust profiles",
    "atvsteer.studies": "atvsteer.studies: design studies and Monte Carlo",
    "atvsteer.scenarios": "atvsteer.scenarios: scenario files and their runs",
}
PACKAGE_PREFIXES = ("dynamics.", "ocp.", "closedloop.", "studies.", "scenarios.")


# --- the API pages -----------------------------------------------------------------
def public_names(room: str) -> list[str]:
    """The names of ``room.__all__`` that the room documents (not its submodules)."""
    mod = importlib.import_module(room)
    return [n for n in mod.__all__ if n != "__version__"
            and not isinstance(getattr(mod, n), types.ModuleType)]


def _modules(room: str) -> list[str]:
    """``room`` and every module below it."""
    import pkgutil

    path = getattr(importlib.import_module(room), "__path__", None)
    if not path:
        return [room]
    return [room] + [m.name for m in pkgutil.walk_packages(path, room + ".")]


def _data_home(room: str, name: str) -> str:
    """The module that assigns the data ``name`` of ``room`` (the room re-exports it)."""
    for mod in _modules(room):
        src = inspect.getsource(importlib.import_module(mod))
        if re.search(rf"^{re.escape(name)}\s*(:[^=\n]*)?=", src, re.M):
            return mod
    return room


def data_doc(room: str, name: str) -> str | None:
    """The ``#:`` comment above the assignment of ``name`` (None without one)."""
    analyzer = ModuleAnalyzer.for_module(_data_home(room, name))
    analyzer.analyze()
    doc = analyzer.attr_docs.get(("", name))
    return "\n".join(doc).strip() if doc else None


def undocumented(room: str) -> list[str]:
    """Public names of ``room`` without a docstring (or a ``#:`` comment, for data)."""
    out = []
    mod = importlib.import_module(room)
    for name in public_names(room):
        obj = getattr(mod, name)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            if not (obj.__doc__ or "").strip():
                out.append(f"{room}.{name}")
        elif not data_doc(room, name):
            out.append(f"{room}.{name}")
    return out


def _kind(obj) -> str:
    return "Classes" if inspect.isclass(obj) else "Functions" if callable(obj) else "Data"


def _room_page(room: str, title: str) -> str:
    mod = importlib.import_module(room)
    lines = [title, "=" * len(title), "", f".. automodule:: {room}", "   :no-members:", "",
             f".. currentmodule:: {room}", ""]
    kinds: dict[str, list[str]] = {"Classes": [], "Functions": [], "Data": []}
    for name in public_names(room):
        kinds[_kind(getattr(mod, name))].append(name)
    for kind, names in kinds.items():
        if not names:
            continue
        lines += [kind, "-" * len(kind), ""]
        if kind == "Data":
            for n in names:
                doc = re.sub(r"(?<=\s)\*(?=[)\s]|$)", r"\\*", data_doc(room, n) or "")
                lines += [f".. py:data:: {n}", ""] + [f"   {t}" for t in doc.splitlines()]
                lines += [""]
            continue
        lines += [".. autosummary::", "   :toctree: generated", "   :nosignatures:"]
        if kind == "Classes":
            lines += ["   :template: class.rst"]
        lines += [""] + [f"   {n}" for n in names] + [""]
    return "\n".join(lines)


def _top_page() -> str:
    """``atvsteer``'s own names: each a link to its entry in its room."""
    import atvsteer

    title = ROOMS["atvsteer"]
    lines = [title, "=" * len(title), "", ".. automodule:: atvsteer", "   :no-members:", "",
             ".. data:: atvsteer.__version__", "",
             "   The installed version (from the package metadata, set in pyproject.toml).",
             "", "Every other name is one of a room's, loaded on first use:", "",
             ".. list-table::", "   :header-rows: 1", "", "   * - name", "     - entry"]
    for sub, names in atvsteer._API.items():
        for n in names:
            role = {"Classes": "class", "Functions": "func", "Data": "data"}[
                _kind(getattr(atvsteer, n))]
            lines += [f"   * - ``atvsteer.{n}``", f"     - :{role}:`atvsteer.{sub}.{n}`"]
    return "\n".join(lines) + "\n"


def write_api_pages(app: Sphinx) -> None:
    """``api/<room>.rst`` for every room, and the check that every name has a docstring."""
    folder = Path(app.srcdir) / "api"
    folder.mkdir(exist_ok=True)
    for room, title in ROOMS.items():
        text = _top_page() if room == "atvsteer" else _room_page(room, title)
        page = folder / f"{room}.rst"
        if not page.exists() or page.read_text() != text:
            page.write_text(text)
    for room in ROOMS:
        if room == "atvsteer":
            continue
        for name in undocumented(room):
            logger.warning(f"public name without a docstring: {name}", type="atvsteer",
                           subtype="undocumented")


# --- references ----------------------------------------------------------------------
def _resolvable(target: str) -> object | None:
    """The package's object named ``target`` (``ocp.solver.solve`` or ``atvsteer....``)."""
    name = target.lstrip("~.")
    if not name.startswith("atvsteer"):
        name = "atvsteer." + name
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        try:
            for attr in parts[k:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        return obj
    return None


_DOCUMENTED: dict[int, str] = {}


def documented_names() -> dict[int, str]:
    """id(object) -> the name of its reference entry (``atvsteer.<room>.<name>``)."""
    if not _DOCUMENTED:
        for room in ROOMS:
            if room == "atvsteer":
                continue
            mod = importlib.import_module(room)
            for n in public_names(room):
                obj = getattr(mod, n)
                if inspect.isclass(obj) or inspect.isfunction(obj):
                    _DOCUMENTED.setdefault(id(obj), f"{room}.{n}")
    return _DOCUMENTED


def _member_entry(target: str) -> str | None:
    """``module.Class.member`` named by its defining module -> its entry's name."""
    head, _, member = target.rpartition(".")
    owner = _resolvable(head)
    if owner is not None and inspect.isclass(owner) and id(owner) in documented_names():
        return f"{documented_names()[id(owner)]}.{member}"
    return None


def _page_object(page: str) -> object | None:
    """The object an API stub page documents (``api/generated/atvsteer.ocp.solve``)."""
    if not page.startswith("api/generated/"):
        return None
    room, _, name = page.rpartition("/")[2].rpartition(".")
    try:
        return getattr(importlib.import_module(room), name)
    except (ImportError, AttributeError):
        return None


def _names_attribute(owner: object, name: str) -> bool:
    """Whether ``name`` is an attribute of the class ``owner`` (fields, annotations)."""
    if not inspect.isclass(owner):
        return False
    for klass in owner.__mro__:
        if name in getattr(klass, "__annotations__", {}) or name in vars(klass):
            return True
    return name in (owner.__doc__ or "")


def missing_reference(app, env, node, contnode):
    """Resolve package references by what they name; internal names become code."""
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "").lstrip("~.")
    domain = env.get_domain("py")
    candidates = []
    mods = [node.get("py:module")]
    documented = _page_object(node.get("refdoc", ""))
    if documented is not None:  # the module that defines the page's object
        mods.insert(0, getattr(documented, "__module__", None))
    for mod in mods:
        if mod and not target.startswith("atvsteer"):
            parent = mod
            while parent:  # relative to the module of the docstring, then its parents
                candidates.append(f"{parent}.{target}")
                parent = parent.rpartition(".")[0]
    if target.startswith(PACKAGE_PREFIXES):
        candidates.append("atvsteer." + target)
    candidates.append(target)
    for cand in list(candidates):
        obj = _resolvable(cand) if cand.startswith("atvsteer") else None
        if obj is not None and id(obj) in documented_names():
            candidates.append(documented_names()[id(obj)])
        member = _member_entry(cand) if cand.startswith("atvsteer") else None
        if member:
            candidates.append(member)
    for cand in dict.fromkeys(candidates):
        new = node.deepcopy()
        new["reftarget"] = cand
        res = domain.resolve_any_xref(env, node["refdoc"], app.builder, cand, new,
                                      contnode)
        if res:
            return res[0][1]
    # an object of the package that the reference entries do not document: code
    for cand in candidates:
        if cand.startswith("atvsteer") and _resolvable(cand) is not None:
            return contnode
    # an attribute (of the page's class, or of a class the target names)
    if node["reftype"] in ("attr", "meth"):
        head, _, name = target.rpartition(".")
        owners = [documented] + [_resolvable(f"{c.rpartition('.')[0]}") for c in candidates
                                 if head and c.endswith(target)]
        if any(_names_attribute(o, name) for o in owners if o is not None):
            return contnode
    return None


SUBSTITUTION_LIKE = re.compile(r"(?<![`\w\\])\|([A-Za-z_][\w.]*)\|(?![`\w])")


def escape_bars(app, what, name, obj, options, lines):
    """``|e_y|`` in a docstring is an absolute value, not a substitution (none is used)."""
    lines[:] = [SUBSTITUTION_LIKE.sub(r"\\|\1\\|", line) for line in lines]


# --- scenario keys -------------------------------------------------------------------
def _type_text(ann) -> str:
    origin = typing.get_origin(ann)
    if origin is typing.Annotated:
        return _type_text(typing.get_args(ann)[0])
    if origin is typing.Literal:
        return " | ".join(repr(a) for a in typing.get_args(ann))
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(ann) if a is not type(None)]
        text = " or ".join(_type_text(a) for a in args)
        return text + ", optional" if len(args) < len(typing.get_args(ann)) else text
    if origin in (list, tuple):
        args = typing.get_args(ann)
        return f"list of {_type_text(args[0])}" if args else "list"
    if origin is dict:
        args = typing.get_args(ann)
        return f"table of {_type_text(args[1])}" if args else "table"
    if ann is type(None):
        return "none"
    if ann is typing.Any:
        return "any"
    if isinstance(ann, type):
        return {"float": "number", "int": "integer", "str": "string", "bool": "boolean",
                "dict": "table"}.get(ann.__name__, f"[{ann.__name__}] table"
                                     if hasattr(ann, "model_fields") else ann.__name__)
    return str(ann).replace("typing.", "")


def _bounds(field) -> str:
    words = []
    seen = list(field.metadata)
    ann = field.annotation
    for a in typing.get_args(ann) or ():
        if typing.get_origin(a) is typing.Annotated:
            seen += list(getattr(a, "__metadata__", ()))
    if typing.get_origin(ann) is typing.Annotated:
        seen += list(ann.__metadata__)
    for m in seen:
        for attr, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="),
                          ("min_length", "at least items:"), ("max_length", "at most items:")):
            v = getattr(m, attr, None)
            if v is not None:
                words.append(f"{sym} {v:g}" if isinstance(v, float) else f"{sym} {v}")
        for sub in getattr(m, "metadata", ()):
            for attr, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
                v = getattr(sub, attr, None)
                if v is not None:
                    words.append(f"{sym} {v:g}")
    return ", ".join(dict.fromkeys(words))


def _default_text(field) -> str:
    from pydantic_core import PydanticUndefined

    if field.is_required():
        return "required"
    if field.default_factory is not None:
        try:
            value = field.default_factory()
        except TypeError:
            return "(computed)"
    else:
        value = field.default
    if value is PydanticUndefined:
        return "required"
    if value is None:
        return "not set"
    if hasattr(value, "model_dump"):
        return "(table defaults)"
    if isinstance(value, float):
        return f"{value:g}"
    return repr(value)


class ScenarioKeys(Directive):
    """``.. scenario-keys:: module:Model``: the keys of one scenario table."""

    required_arguments = 1
    option_spec = {"table": directives.unchanged}

    def run(self):
        module, _, cls = self.arguments[0].partition(":")
        model = getattr(importlib.import_module(module), cls)
        table = nodes.table()
        group = nodes.tgroup(cols=4)
        table += group
        for width in (22, 30, 18, 30):
            group += nodes.colspec(colwidth=width)
        head = nodes.thead()
        group += head
        body = nodes.tbody()
        group += body

        def row(cells, into):
            r = nodes.row()
            for c in cells:
                entry = nodes.entry()
                entry += nodes.paragraph(text="") if not c else nodes.paragraph(
                    "", "", nodes.literal(text=c) if c is cells[0] else nodes.Text(c))
                r += entry
            into += r

        row(["key", "type", "default", "allowed"], head)
        for name, field in model.model_fields.items():
            key = field.alias or name
            row([key, _type_text(field.annotation), _default_text(field), _bounds(field)],
                body)
        title = self.options.get("table")
        if title:
            table.insert(0, nodes.title(text=title))
        return [table]


# --- model.md math -------------------------------------------------------------------
GITHUB_MATH = re.compile(r"\$`(.+?)`\$")


LOCAL_LINK = re.compile(r"(?<!!)\[([^\]]*)\]\((?!https?:|#|/)([^)\s]+)\)")


def include_read(app, relative_path, parent_docname, content):
    """Links of the included results report to its files, relative to ``results/``."""
    if Path(relative_path).as_posix().endswith("results/README.md"):
        content[0] = LOCAL_LINK.sub(lambda m: f"[{m.group(1)}](../results/{m.group(2)})",
                                    content[0])


def source_read(app, docname, source):
    """GitHub's inline math ``$`x`$`` as MyST's ``$x$`` (docs/model.md)."""
    if docname == "model":
        source[0] = GITHUB_MATH.sub(lambda m: f"${m.group(1)}$", source[0])


# --- the gallery's scraper -----------------------------------------------------------
_SHOWN: dict[str, set] = {}


def written_scraper(block, block_vars, gallery_conf, **kwargs):
    """The images an example wrote (paths in its namespace) and its open figures."""
    from matplotlib.figure import Figure
    from sphinx_gallery.scrapers import figure_rst

    src = str(block_vars["src_file"])
    shown = _SHOWN.setdefault(src, set())
    found = []
    for value in list(block_vars["example_globals"].values()):
        items = value if isinstance(value, (list, tuple)) else [value]
        for item in items:
            if isinstance(item, Path) and item.suffix in (".png", ".gif") and item.exists():
                key = ("file", str(item.resolve()))
            elif isinstance(item, Figure):
                key = ("figure", id(item))
            else:
                continue
            if key not in shown:
                shown.add(key)
                found.append(item)
    paths = []
    it = block_vars["image_path_iterator"]
    for item in found:
        target = Path(next(it))
        if isinstance(item, Path):
            target = target.with_suffix(item.suffix)
            shutil.copyfile(item, target)
        else:
            item.savefig(target, dpi=90)
        paths.append(target)
    # one full-width image each (a block's images would otherwise be thumbnails in a row)
    return "".join(figure_rst([p], gallery_conf["src_dir"]) for p in paths)


def setup(app: Sphinx) -> dict:
    """Register the directive and the hooks."""
    app.add_directive("scenario-keys", ScenarioKeys)
    app.connect("config-inited", lambda app, config: write_api_pages(app), priority=100)
    app.connect("missing-reference", missing_reference)
    app.connect("source-read", source_read)
    app.connect("include-read", include_read)
    app.connect("autodoc-process-docstring", escape_bars)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
