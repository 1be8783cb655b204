"""``cspk demo`` compiles its kernels before the run and says so while it waits."""

import logging
import time

from numba.core import event

from bmi_cspk import demo
from bmi_cspk.cli import main


class _Records(logging.Handler):
    def __init__(self):
        super().__init__(logging.INFO)
        self.messages = []

    def emit(self, record):
        self.messages.append(record.getMessage())


def _capture(monkeypatch):
    """The messages of the ``bmi_cspk`` logger from now on (its handlers set aside)."""
    logger = logging.getLogger("bmi_cspk")
    handler = _Records()
    monkeypatch.setattr(logger, "handlers", [handler])
    monkeypatch.setattr(logger, "level", logging.INFO)
    return handler


def test_a_slow_compile_is_announced_while_it_runs_and_timed_after(monkeypatch):
    handler = _capture(monkeypatch)
    during = []

    def slow_step(case):  # the compile, and the notices logged while it lasted
        time.sleep(0.5)
        during.extend(handler.messages)

    monkeypatch.setattr(demo, "COMPILE_NOTICE_S", 0.05)
    monkeypatch.setattr(demo, "_step_small_grid", slow_step)
    elapsed = demo.compile_kernels(demo.QUICK)
    assert elapsed >= 0.5
    # the notice came while the compile still ran, and names numba's cache folder
    assert len(during) == 1 and during[0].startswith("compiling the numerical kernels (first run only")
    assert "cached in " in during[0]
    assert handler.messages[0] == during[0] and len(handler.messages) == 2
    assert handler.messages[1].startswith("kernels compiled in ")
    assert float(handler.messages[1].split()[3]) >= 0.5


def test_kernels_from_the_cache_say_nothing(monkeypatch):
    handler = _capture(monkeypatch)
    monkeypatch.setattr(demo, "_step_small_grid", lambda case: None)
    assert demo.compile_kernels(demo.QUICK) < demo.COMPILE_NOTICE_S
    time.sleep(1.5 * demo.COMPILE_NOTICE_S)  # a cancelled notice never comes late
    assert handler.messages == []


def test_the_demo_run_compiles_nothing_after_compile_kernels(tmp_path):
    demo.compile_kernels(demo.QUICK)
    compiled = event.RecordingListener()
    with event.install_listener("numba:compile", compiled):
        demo.run_demo(tmp_path, quick=True, progress=False)
    names = {e.data["dispatcher"].py_func.__qualname__ for _, e in compiled.buffer if e.is_start}
    assert names == set(), f"compiled during the demo's run, with no notice: {sorted(names)}"


def test_cspk_demo_prints_the_notice_and_quiet_hides_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(demo, "COMPILE_NOTICE_S", 0.05)
    monkeypatch.setattr(demo, "_step_small_grid", lambda case: time.sleep(0.3))
    assert main(["demo", "--quick", "--output", str(tmp_path)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert any(line.startswith("cspk: compiling the numerical kernels") for line in err)
    assert any(line.startswith("cspk: kernels compiled in ") for line in err)
    assert main(["--quiet", "demo", "--quick", "--output", str(tmp_path)]) == 0
    assert "compiling" not in capsys.readouterr().err
