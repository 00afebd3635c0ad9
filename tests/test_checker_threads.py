"""One checker queried from two threads at once gives the single-threaded answers (the
checkers' scratch buffers, pin's Data and the compiled model's buffers are shared; ctypes
releases the GIL during a compiled call)."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from manipplan.collision import make_checker, native
from manipplan.scene.model import Obstacle, Pose, Scene, Shape

SCENE = Scene(obstacles=(
    Obstacle("b", Shape("box", size=(0.3, 0.3, 0.3)), Pose((0.45, 0.0, 0.45), (0, 0, 0, 1))),
    Obstacle("c", Shape("sphere", radius=0.15), Pose((0.0, 0.45, 0.5), (0, 0, 0, 1))),
))


def _two_threads(fn, items):  # noqa: ANN001, ANN202
    """fn over items split between two threads started together; answers in item order."""
    out: list = [None] * len(items)
    go = threading.Barrier(2)

    def work(k: int) -> None:
        go.wait()
        for i in range(k, len(items), 2):
            out[i] = fn(items[i])

    ts = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    return out


@pytest.mark.parametrize("path", ["compiled", "numba", "coal-plain"])
def test_two_threads_give_the_single_threaded_answers(panda, path, monkeypatch):
    if path == "numba":
        monkeypatch.setattr(native, "_STATE", {})
        monkeypatch.setenv("MANIPPLAN_NATIVE", "off")
    chk = make_checker(panda, SCENE, "coal-plain" if path == "coal-plain" else "coal")
    if path == "compiled" and chk.native is None:
        pytest.skip(f"compiled checker unavailable: {chk.native_reason}")
    rng = np.random.default_rng(0)
    Q = rng.uniform(panda.lower, panda.upper, size=(3000 if path != "coal-plain" else 600, panda.dof))
    want = [chk.is_valid(q) for q in Q]
    assert 0.2 < np.mean(want) < 0.9  # both answers are common
    for _ in range(2):
        assert _two_threads(chk.is_valid, list(Q)) == want
    if path == "coal-plain":
        return
    segs = [(Q[i], Q[i] + 0.2 * (Q[i + 1] - Q[i])) for i in range(0, 400, 2)]
    want_s = [chk.segment_valid(a, b, 0.02) for a, b in segs]
    assert _two_threads(lambda ab: chk.segment_valid(ab[0], ab[1], 0.02), segs) == want_s
    batches = [Q[i:i + 50] for i in range(0, 1000, 50)]
    want_b = [chk.is_valid_batch(B).tolist() for B in batches]
    assert _two_threads(lambda B: chk.is_valid_batch(B).tolist(), batches) == want_b
