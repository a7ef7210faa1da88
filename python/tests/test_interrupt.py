"""Ctrl-C from Python: a long call stops between frames and raises KeyboardInterrupt, leaving no
file; and a call never takes Python's SIGINT and SIGTERM handling away (cbmot installed its own
on the first replay, so that Ctrl-C did nothing for the rest of the process)."""

import os
import signal
import threading
import time

import pytest

import cbmot


def test_python_keeps_its_signal_handlers_after_a_replay(tmp_path):
    before = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    cbmot.replay(out=tmp_path / "r.rrd", frame_range="0..2")
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1)
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_ctrl_c_during_a_replay_raises_keyboard_interrupt_and_writes_nothing(tmp_path, monkeypatch):
    # The write of the recording's temporary file stalls 1.5 s (the fault-injection hook), so
    # that the signal surely comes while the replay runs.
    monkeypatch.setenv("CBMOT_FAULT_STALL_MS", "1500")
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        cbmot.replay(out=tmp_path / "r.rrd")
    timer.join()
    assert time.monotonic() - t0 < 30
    assert list(tmp_path.iterdir()) == []
