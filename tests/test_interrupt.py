"""Ctrl-C: exit status 130 at once, nothing written, earlier output untouched."""

import os
import signal
import subprocess
import sys
import time

import pytest
from texts import ocp_lane_change

from atvsteer.dynamics.interrupt import check, interrupted, interruptible

OCP = ocp_lane_change(400)

LONG_SIM = """
layout = "articulated"
preset = "full_size"
duration = 3600.0
speed = 2.0
sample_dt = 0.05
[steering]
rate = 2.0
hold = 20.0
[integrator]
method = "radau"
step = 0.01
"""


def default_sigint():
    """In a child: SIGINT as at a terminal, whatever this test run inherited.

    A job started in the background of a non-interactive shell has SIGINT ignored, and
    its children inherit that; a Ctrl-C test must not depend on how the run was started.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def default_int_handler():
    """Python's own SIGINT handler for an in-process test, restored afterwards."""
    before = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def _start(tmp_path, command, text, **env_extra):
    scen = tmp_path / "s.toml"
    scen.write_text(text)
    out = tmp_path / "out"
    out.mkdir()
    (out / "earlier.csv").write_text("earlier result\n")
    env = dict(os.environ, ATVSTEER_PROGRESS="1", **env_extra)
    proc = subprocess.Popen([sys.executable, "-m", "atvsteer.scenarios.cli", command, str(scen),
                             "--out", str(out)], stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=default_sigint)
    return proc, out


def _assert_interrupted(proc, out, tmp_path):
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=60)[1]
    assert time.perf_counter() - t0 < 20, "did not stop at once"
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("error: interrupted")
    assert sorted(p.name for p in out.iterdir()) == ["earlier.csv"]
    assert (out / "earlier.csv").read_text() == "earlier result\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "s.toml"]  # no staging


def test_sigint_during_ipopt_solve(tmp_path):
    proc, out = _start(tmp_path, "optimize", OCP)
    for line in proc.stderr:  # wait for the solve to start, then interrupt it
        if "solving with ipopt" in line:
            break
    else:
        pytest.fail("the solve never started")
    time.sleep(1.0)
    assert proc.poll() is None, "the solve finished before the interrupt"
    _assert_interrupted(proc, out, tmp_path)


def test_sigint_during_a_long_integration(tmp_path, tmp_path_factory):
    # 360,000 fixed Radau steps with an empty cache of compiled code: minutes of
    # integration, so the interrupt lands in it however fast the machine is. The test
    # waits for the progress bar's first update (written with carriage returns, so read
    # by the character) rather than for a fixed time: a sleep raced the run's end once
    # the simulator got faster.
    cache = str(tmp_path_factory.mktemp("empty_cache"))
    proc, out = _start(tmp_path, "simulate", LONG_SIM, ATVSTEER_CACHE=cache)
    seen = ""
    while "s simulated" not in seen:
        ch = proc.stderr.read(1)
        if not ch:
            pytest.fail(f"the simulation ended before its progress showed: {seen[-300:]}")
        seen += ch
    assert proc.poll() is None, "the simulation finished before the interrupt"
    _assert_interrupted(proc, out, tmp_path)


def test_interruptible_records_and_restores(default_int_handler):
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        with interruptible():
            assert signal.getsignal(signal.SIGINT) is not before
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.5)
            except KeyboardInterrupt:
                pass  # what a CasADi call would swallow
            assert interrupted()
            check()
    assert signal.getsignal(signal.SIGINT) is before
    with interruptible():
        assert not interrupted()
        check()  # no signal since: does not raise


def test_c_stderr_is_replayed_unless_a_signal_broke_the_call(capfd, monkeypatch):
    from atvsteer.dynamics import interrupt
    from atvsteer.dynamics.interrupt import c_stderr_held

    monkeypatch.setitem(interrupt._STATE, "hit", False)
    with c_stderr_held():
        os.write(2, b"a warning from C\n")
    assert capfd.readouterr().err == "a warning from C\n"  # kept, after the call
    with c_stderr_held():
        os.write(2, b"At t = 0.1, the residual function failed unrecoverably.\n")
        interrupt._STATE["hit"] = True  # a Ctrl-C arrived during the call
    assert capfd.readouterr().err == ""  # dropped: the command says it in one line


@pytest.mark.parametrize("method", ["radau", "idas"])
def test_a_signal_that_a_casadi_call_swallowed_stops_the_run_at_the_next_call(
        default_int_handler, method, monkeypatch):
    """CasADi can run the signal handler inside a call and return normally (read from one
    test run, where a Radau simulation went on for over a minute after a Ctrl-C). Every
    call is followed by :func:`check`, so the run stops at the next one.
    """
    from atvsteer.dynamics import build_model, interrupt, vehicle_from_preset
    from atvsteer.dynamics.programs import ramp_hold
    from atvsteer.dynamics.simulate import CHUNK, simulate

    m = build_model(vehicle_from_preset("scale_model", "articulated"))
    monkeypatch.setitem(interrupt._STATE, "hit", False)  # restored afterwards
    seen = []

    def swallowed(t):  # after the first segment: as if a call had swallowed a signal
        seen.append(t)
        interrupt._STATE["hit"] = True

    dt = 0.05
    with pytest.raises(KeyboardInterrupt):
        simulate(m, ramp_hold(m, 0.2, 0.05), 3 * CHUNK * dt, dt, method=method,
                 progress=swallowed, compile=False)
    assert len(seen) == 1  # stopped in the second of three segments, not at the end
