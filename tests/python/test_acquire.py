# gonio.acquire on the simulated rig: progress callbacks, Ctrl-C (a real SIGINT) and an exception
# from the callback stop the session after the current sample, and resume=True finishes it with
# the same samples as an uninterrupted run.
import os
import signal
import threading

import numpy as np
import pytest

import gonio

DEVICE = "sim:material=plastic,seed=4"
PLAN = "random:300"


def read_packed(session):
    return gonio.read(session / "samples.csv")


def assert_same_samples(a, b):
    assert len(a) == len(b)
    for name in ["theta_i_rad", "phi_i_rad", "theta_o_rad", "phi_o_rad"]:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.sigma, b.sigma)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    session = tmp_path_factory.mktemp("acq") / "whole"
    calls = []
    summary = gonio.acquire(DEVICE, PLAN, session, progress=lambda d, t: calls.append((d, t)))
    return session, summary, calls


def test_a_whole_acquisition_reports_progress(uninterrupted):
    session, summary, calls = uninterrupted
    assert summary["outcome"] == "complete"
    assert summary["measured"] == summary["packed"] == len(read_packed(session))
    assert summary["output"] == str(session / "samples.csv")
    done = [d for d, _ in calls]
    assert done == sorted(done) and done[0] == 1
    assert calls[-1] == (summary["measured"], summary["planned"] - summary["unreachable"])
    assert all(t == 300 for _, t in calls[:-1])


def test_ctrl_c_stops_it_and_resume_finishes_it(tmp_path, uninterrupted):
    session = tmp_path / "s"

    def progress(done, total):
        if done == 120:
            os.kill(os.getpid(), signal.SIGINT)  # what Ctrl-C sends

    with pytest.raises(KeyboardInterrupt):
        gonio.acquire(DEVICE, PLAN, session, progress=progress)
    assert (session / "session.json").exists() and not (session / "samples.csv").exists()
    resumed = []
    summary = gonio.acquire(DEVICE, None, session, resume=True,
                            progress=lambda d, t: resumed.append(d))
    assert summary["outcome"] == "complete" and 0 < summary["measured_this_run"] < 300
    assert resumed[0] > 120
    assert_same_samples(read_packed(session), read_packed(uninterrupted[0]))


def test_a_signal_from_outside_stops_it_whenever_it_comes(tmp_path, uninterrupted):
    # SIGINT from another thread at some moment of the run (homing, calibration or measuring).
    session = tmp_path / "s"
    timer = threading.Timer(0.05, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            gonio.acquire(DEVICE, PLAN, session, realtime=False,
                          progress=lambda d, t: __import__("time").sleep(0.002))
    finally:
        timer.cancel()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # Python's is back
    gonio.acquire(DEVICE, None, session, resume=True)
    assert_same_samples(read_packed(session), read_packed(uninterrupted[0]))


def test_an_exception_from_the_callback_stops_it_the_same_way(tmp_path, uninterrupted):
    session = tmp_path / "s"

    class Enough(Exception):
        pass

    def progress(done, total):
        if done == 50:
            raise Enough()

    with pytest.raises(Enough):
        gonio.acquire(DEVICE, PLAN, session, progress=progress)
    gonio.acquire(DEVICE, PLAN, session, resume=True)  # the same plan may be given again
    assert_same_samples(read_packed(session), read_packed(uninterrupted[0]))


def test_other_threads_run_while_it_measures(tmp_path):
    # The GIL is released while the session runs: a Python thread makes progress meanwhile.
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(1)

    t = threading.Thread(target=count)
    t.start()
    try:
        gonio.acquire(DEVICE, "random:600", tmp_path / "s", pack=False)
    finally:
        stop.set()
        t.join()
    assert len(ticks) > 0


def test_output_and_no_pack(tmp_path):
    summary = gonio.acquire(DEVICE, "random:50", tmp_path / "s", output=tmp_path / "out.exr")
    assert summary["output"] == str(tmp_path / "out.exr")
    assert len(gonio.read(tmp_path / "out.exr")) == summary["packed"]
    quiet = gonio.acquire(DEVICE, "random:50", tmp_path / "t", pack=False)
    assert "packed" not in quiet and not (tmp_path / "t" / "samples.csv").exists()
