"""The documentation site: every public name documented, every example in the gallery,
and the whole build with warnings as errors (about 50 s: the gallery runs the examples,
which is also their end-to-end test)."""

import html
import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]
DOCS = ROOT / "docs"


def _ext():
    spec = importlib.util.spec_from_file_location("atvdocs", DOCS / "_ext" / "atvdocs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_public_name_has_a_docstring():
    ext = _ext()
    missing = [n for room in ext.ROOMS if room != "atvsteer" for n in ext.undocumented(room)]
    assert not missing, missing


def test_the_check_would_see_a_missing_docstring(monkeypatch):
    ext = _ext()
    import atvsteer.ocp as ocp

    def bare(x: int) -> int:
        return x

    monkeypatch.setattr(ocp, "bare", bare, raising=False)
    monkeypatch.setattr(ocp, "__all__", [*ocp.__all__, "bare"])
    assert ext.undocumented("atvsteer.ocp") == ["atvsteer.ocp.bare"]


def test_every_room_name_is_on_its_reference_page():
    ext = _ext()
    for room in ext.ROOMS:
        if room == "atvsteer":
            continue
        page = ext._room_page(room, ext.ROOMS[room])
        for name in ext.public_names(room):
            assert re.search(rf"^   ({re.escape(name)}|\.\. py:data:: {re.escape(name)})$",
                             page, re.M) or f".. py:data:: {name}" in page, (room, name)


def test_every_example_is_in_the_gallery():
    conf = (DOCS / "conf.py").read_text()
    pattern = re.search(r'"filename_pattern": r"([^"]+)"', conf).group(1)
    assert '"examples_dirs": "../examples"' in conf
    examples = sorted((ROOT / "examples").glob("*.py"))
    assert examples and all(re.search(pattern, str(p)) for p in examples)
    for p in examples:  # sphinx-gallery needs an RST title as the docstring's first lines
        first, underline = p.read_text().split("\n")[:2]
        assert first.startswith('"""') and set(underline) == {"="}, p.name
        assert len(underline) >= len(first) - 3, p.name


def test_scenario_key_tables_read_the_schema():
    from atvsteer.scenarios.ocp_run import OcpSpec

    ext = _ext()
    field = OcpSpec.model_fields["zeta_max"]
    assert ext._default_text(field) == f"{field.default:g}"
    assert "> 0" in ext._bounds(field) and "<= 90" in ext._bounds(field)
    assert ext._type_text(OcpSpec.model_fields["solver"].annotation) == "'ipopt' | 'fatrop'"


def test_the_site_builds_without_a_warning(tmp_path):
    """The README's docs command, on a copy of docs/ (the build writes into its source)."""
    src = tmp_path / "repo"
    src.mkdir()
    shutil.copytree(DOCS, src / "docs", ignore=shutil.ignore_patterns(
        "_build", "auto_examples", "generated", "atvsteer*.rst", "sg_execution_times.rst"))
    for name in ("examples", "results", "README.md", "CHANGELOG.md"):
        (src / name).symlink_to(ROOT / name)
    out = tmp_path / "html"
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-n", "-q",
                           "-b", "html", str(src / "docs"), str(out)],
                          capture_output=True, text=True, timeout=1800,
                          env={**os.environ, "ATVSTEER_GALLERY_OUT": str(tmp_path / "gallery")})
    assert proc.returncode == 0, proc.stderr[-4000:]
    # every public name has its entry in the inventory
    from sphinx.util.inventory import InventoryFile

    with open(out / "objects.inv", "rb") as fh:
        inv = InventoryFile.load(fh, "", lambda a, b: b)
    documented = {name for kind in inv.values() for name in kind}
    ext = _ext()
    for room in ext.ROOMS:
        if room == "atvsteer":
            continue
        for name in ext.public_names(room):
            assert f"{room}.{name}" in documented, f"{room}.{name}"
    # every example is a gallery page with its figures, and it ran end to end on small
    # settings (the build runs each as a script with --quick; this is the examples' test):
    # the files its output says it wrote are there, and not empty
    for p in (ROOT / "examples").glob("*.py"):
        page = (out / "auto_examples" / f"{p.stem}.html").read_text()
        assert re.search(r'<img [^>]*src="../_images/sphx_glr_' + p.stem, page), p.stem
        wrote = [Path(html.unescape(f)) for f in re.findall(r"^wrote (\S+)$", page, re.M)]
        assert wrote, f"{p.stem} says it wrote no file"
        for f in wrote:
            assert f.is_relative_to(tmp_path / "gallery"), f
            assert f.exists() and f.stat().st_size > 10_000, f
    # the model's equations rendered
    assert 'class="math' in (out / "model.html").read_text()
