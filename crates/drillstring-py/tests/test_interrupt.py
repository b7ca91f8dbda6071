"""Long runs stay responsive: the GIL is released while the engine runs, and Ctrl-C (a
SIGINT, here sent from a thread with `_thread.interrupt_main`) stops a run with
KeyboardInterrupt."""

import _thread
import threading
import time

import pytest

import drillstring as ds
from conftest import SHORT_ENSEMBLE


def interrupt_after(seconds):
    timer = threading.Timer(seconds, _thread.interrupt_main)
    timer.start()
    return timer


def test_ctrl_c_stops_a_monte_carlo_run_between_chunks():
    case = ds.Case.from_toml(SHORT_ENSEMBLE)
    seen = []
    timer = interrupt_after(0.5)
    with pytest.raises(KeyboardInterrupt):
        ds.monte_carlo(case, samples=100_000, threads=1, progress=lambda done, total: seen.append(done))
    timer.join()
    # Stopped long before the end: a few chunks ran, not 100 000 samples.
    assert not seen or seen[-1] < 100_000


def test_ctrl_c_stops_a_deterministic_run():
    case = ds.Case.from_toml('[simulation]\nduration = "5000 s"\n')
    seen = []
    timer = interrupt_after(0.3)
    with pytest.raises(KeyboardInterrupt):
        ds.simulate(case, progress=lambda t, total: seen.append(t))
    timer.join()
    assert not seen or seen[-1] < 5000


def test_an_exception_in_the_progress_callable_stops_the_run():
    def fail(done, total):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        ds.monte_carlo(ds.Case.from_toml(SHORT_ENSEMBLE), samples=64, threads=1, progress=fail)


def count_until(stop, counts):
    n = 0
    while not stop.is_set():
        n += 1
    counts.append(n)


def test_a_python_thread_runs_while_the_engine_does():
    # A thread counts while an ensemble runs on one engine thread. Held for the run, the GIL
    # would let it count only in the 5 ms switch intervals at the 16 chunk boundaries, under
    # 10 % of the time; released, it counts at about its rate alone (the machine has 2 cores).
    alone = threading.Event()
    counts = []
    thread = threading.Thread(target=count_until, args=(alone, counts))
    start = time.perf_counter()
    thread.start()
    time.sleep(0.3)
    alone.set()
    thread.join()
    rate_alone = counts.pop() / (time.perf_counter() - start)

    case = ds.Case.from_toml(SHORT_ENSEMBLE)
    stop = threading.Event()
    thread = threading.Thread(target=count_until, args=(stop, counts))
    start = time.perf_counter()
    thread.start()
    mc = ds.monte_carlo(case, samples=512, threads=1)
    stop.set()
    elapsed = time.perf_counter() - start
    thread.join()
    assert mc.summary["samples"] == 512
    assert counts[0] / elapsed > 0.3 * rate_alone
