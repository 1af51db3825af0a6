"""The compile cache's machinery: build policies, one compile per library, the queue."""

import threading

import pytest

from atvsteer.dynamics import codegen


def test_the_default_policy_is_background_and_a_block_sets_another():
    assert codegen.build_policy() == codegen.BUILD_POLICIES[0] == "background"
    with codegen.policy_set("now"):
        assert codegen.build_policy() == "now"
    assert codegen.build_policy() == "background"


def test_an_unknown_policy_is_refused_and_changes_nothing():
    with pytest.raises(ValueError, match="'later'.*background, now"):
        codegen.set_build_policy("later")
    assert codegen.build_policy() == "background"


def test_a_policy_set_for_a_block_is_undone_when_the_block_fails():
    with pytest.raises(RuntimeError), codegen.policy_set("now"):
        raise RuntimeError("boom")
    assert codegen.build_policy() == "background"


def _source(tmp_path):
    src = tmp_path / "f.c"
    src.write_text("double f(double x) { return 2 * x; }\n")
    return src


@pytest.mark.skipif(codegen.find_compiler() is None, reason="no C compiler")
def test_two_callers_at_once_compile_a_library_once(tmp_path, monkeypatch):
    calls = []
    real = codegen.compile_now

    def counted(*args):
        calls.append(args)
        return real(*args)

    monkeypatch.setattr(codegen, "compile_now", counted)
    src, lib = _source(tmp_path), tmp_path / "f-O1.so"
    spent = []
    threads = [threading.Thread(target=lambda: spent.append(codegen.compile_once(
        codegen.find_compiler(), src, lib, "-O1"))) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert lib.exists() and len(calls) == 1
    assert sorted(s > 0 for s in spent) == [False, True]  # one compiled, one found it
    assert codegen.compile_once(codegen.find_compiler(), src, lib, "-O1") == 0.0


def test_background_compiles_queue_one_at_a_time_at_a_lower_priority(tmp_path, monkeypatch):
    started = []
    monkeypatch.delenv(codegen.BACKGROUND_ENV, raising=False)
    monkeypatch.setattr(codegen.subprocess, "Popen", lambda *a, **k: started.append(a[0]))
    monkeypatch.setattr(codegen.shutil, "which", lambda name: f"/usr/bin/{name}")
    assert codegen.compile_in_background("cc", _source(tmp_path), tmp_path / "f-O1.so", "-O1")
    cmd = started[0][-1]
    assert cmd.startswith(f"flock {tmp_path / '.background.lock'} nice -n 10 cc ")
