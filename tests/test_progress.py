"""Stages and bars: plain lines off a terminal, the rollout's estimate after the compile, Ctrl-C held."""

import io
import os
import signal

import pytest

from mjx_walk.progress import Reporter


def test_stage_prints_its_name_before_and_its_time_after():
    buf = io.StringIO()
    rep = Reporter(buf)
    with rep.stage("compiling the rollout"):
        assert buf.getvalue() == "compiling the rollout ...\n"  # said before the wait
    assert buf.getvalue().splitlines()[1].startswith("  done in ")


def test_rollout_lines_every_tenth_and_time_left_from_the_rollout_alone():
    buf = io.StringIO()
    bar = Reporter(buf).rollout()
    bar(0.0, 100.0, 0.0)  # the engine's first call, right after compiling: no line, clock starts
    for k in range(1, 11):
        bar(10.0 * k, 100.0, 1.0 * k)
    bar.close()
    lines = buf.getvalue().splitlines()
    assert len(lines) == 10
    assert lines[0].startswith("  simulating: 10.0/100.0 s")
    assert "~0 s left" in lines[-1]


def test_quiet_prints_nothing():
    buf = io.StringIO()
    rep = Reporter(buf, quiet=True)
    with rep.stage("x"):
        pass
    b = rep.rollout()
    b(0.0, 1.0, 0.0)
    b(1.0, 1.0, 1.0)
    b.close()
    assert buf.getvalue() == ""


def test_first_ctrl_c_is_held_until_the_next_segment():
    bar = Reporter(io.StringIO()).rollout()
    old = signal.getsignal(signal.SIGINT)
    bar(0.0, 10.0, 0.0)  # installs the handler
    os.kill(os.getpid(), signal.SIGINT)  # held: no exception here
    with pytest.raises(KeyboardInterrupt):
        bar(1.0, 10.0, 1.0)  # raised between segments
    bar.close()
    assert signal.getsignal(signal.SIGINT) is old
