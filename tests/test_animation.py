"""Animations of runs: frames, outlines to scale, several runs in one GIF."""

import math

import numpy as np
import pytest
from PIL import Image

from atvsteer.dynamics import build_model, vehicle_from_preset
from atvsteer.dynamics.animation import (
    HULL_OVER_CONTACT,
    frame_indices,
    save_animation,
    unit_outline,
)
from atvsteer.dynamics.programs import ramp_hold, track_ramp
from atvsteer.dynamics.simulate import simulate
from atvsteer.ocp.path import lane_change


def test_frame_indices_spread_over_the_run_and_keep_both_ends():
    t = np.linspace(0.0, 10.0, 201)
    idx = frame_indices(t, 25)
    assert len(idx) == 25 and idx[0] == 0 and idx[-1] == 200
    assert np.all(np.diff(t[idx]) > 0.35) and np.all(np.diff(t[idx]) < 0.46)
    assert len(frame_indices(t[:10], 25)) == 10  # never more frames than samples
    with pytest.raises(ValueError, match="frames"):
        frame_indices(t, 1)


def test_unit_outline_is_to_scale_and_turns_with_the_yaw():
    unit = vehicle_from_preset("full_size", "single").front
    yaw = math.radians(30.0)
    hull, left, right = unit_outline(unit, 2.0, -1.0, yaw)
    np.testing.assert_allclose(hull.mean(axis=0), [2.0, -1.0], atol=1e-12)
    side = np.linalg.norm(hull[0] - hull[3])  # front-left to rear-left corner
    assert side == pytest.approx(HULL_OVER_CONTACT * unit.contact_length)
    to_left = left.mean(axis=0) - [2.0, -1.0]  # the left track is at +B/2 to the left
    np.testing.assert_allclose(to_left, unit.tread / 2 * np.array(
        [-math.sin(yaw), math.cos(yaw)]), atol=1e-12)
    np.testing.assert_allclose(right.mean(axis=0) - [2.0, -1.0], -to_left, atol=1e-12)


def test_two_runs_in_one_gif_with_the_corridor(tmp_path):
    runs, vehicles = {}, {}
    for layout in ("articulated", "coupled"):
        v = vehicle_from_preset("scale_model", layout)
        m = build_model(v)
        prog = ramp_hold(m, 0.2, 0.05) if layout == "articulated" else track_ramp(
            m, 0.2, 1.1, 1.0)
        runs[layout], vehicles[layout] = simulate(m, prog, 2.0, 0.1), v
    path = lane_change(0.1, 0.4, lead_in=0.05, lead_out=0.05)
    n = save_animation(runs, vehicles, tmp_path / "a.gif", corridor=(path, 0.02), frames=8)
    assert n == 8
    with Image.open(tmp_path / "a.gif") as gif:
        assert gif.n_frames == 8
        first = np.asarray(gif.convert("RGB"))
        gif.seek(7)
        last = np.asarray(gif.convert("RGB"))
    assert np.any(first != last)  # the units moved


def test_a_run_without_its_vehicle_is_refused(tmp_path):
    v = vehicle_from_preset("scale_model", "single")
    m = build_model(v)
    run = simulate(m, track_ramp(m, 0.2, 1.1, 1.0), 1.0, 0.1)
    with pytest.raises(ValueError, match="no vehicle for run"):
        save_animation({"a": run}, {"b": v}, tmp_path / "a.gif")
    assert not (tmp_path / "a.gif").exists()


def test_each_run_gets_its_own_plane_and_a_failed_run_says_so(tmp_path, monkeypatch):
    """Vehicles on one path would hide each other: a plane per run; the side panels
    overlay them. A run that failed is labelled so; progress hears every frame."""
    import atvsteer.dynamics.animation as anim

    made = []
    real = anim.subplots

    def spy(*a, **k):
        fig, axes = real(*a, **k)
        made.append(fig)
        return fig, axes

    monkeypatch.setattr(anim, "subplots", spy)
    runs, vehicles = {}, {}
    for name in ("one", "two", "three"):
        v = vehicle_from_preset("scale_model", "single")
        m = build_model(v)
        runs[name], vehicles[name] = simulate(m, track_ramp(m, 0.2, 1.1, 1.0), 1.0, 0.1), v
    runs["three"].success = False
    runs["three"].stats["message"] = "jackknifed (test)"
    frames = []
    n = save_animation(runs, vehicles, tmp_path / "a.gif", frames=6,
                       progress=lambda: frames.append(1))
    assert n == 6 and len(frames) == 6
    fig = made[0]
    planes = [ax for ax in fig.axes if ax.get_ylabel() == "Y (m)"]
    assert len(planes) == 3
    labels = [t.get_text() for ax in planes for t in ax.get_legend().get_texts()]
    assert "three: front CG (run failed)" in labels and "one: front CG" in labels
    assert any("three stopped at t = 1.0 s: jackknifed (test)" in t.get_text()
               for ax in planes for t in ax.texts)


@pytest.mark.parametrize("follow", [False, True], ids=["whole view", "view follows"])
def test_each_frame_is_the_whole_figure_drawn(follow):
    """A frame draws only what moves over a background drawn once: its pixels must be
    those of the whole figure drawn at that time (the view that follows the vehicle
    changes a plane's limits and ticks on every frame)."""
    import io

    from atvsteer.dynamics.animation import _frames

    v = vehicle_from_preset("scale_model", "articulated")
    m = build_model(v)
    run = simulate(m, ramp_hold(m, 1.0, 0.05, hold=0.1) if follow else ramp_hold(m, 0.2, 0.05),
                   8.0 if follow else 2.0, 0.1)
    other = simulate(m, ramp_hold(m, -0.1, 0.05), 3.0, 0.1)  # ends early, stays put
    path = lane_change(0.1, 6.0 if follow else 0.4, lead_in=0.05, lead_out=0.05)
    n, views = 0, set()
    for image, fig in _frames({"a": run, "b": other}, {"a": v, "b": v},
                              corridor=(path, 0.02), frames=5, title="", dpi=40):
        buf = io.BytesIO()
        fig.savefig(buf, format="rgba", dpi=40)
        w, h = image.size
        whole = np.frombuffer(buf.getvalue(), np.uint8).reshape(h, w, 4)[..., :3]
        np.testing.assert_array_equal(np.asarray(image.convert("RGB")), whole)
        n += 1
        plane = next(ax for ax in fig.axes if ax.get_ylabel() == "Y (m)")
        views.add(plane.get_xlim())
    assert n == 5
    assert (len(views) == 5) if follow else (len(views) == 1), views
