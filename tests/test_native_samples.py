"""A timed trajectory's samples from the compiled library (mpn_sample_timed) are the numpy
path's (Trajectory.path_state + _at_state) to the bit, inside, at and beyond the ends."""

from __future__ import annotations

import numpy as np
import pytest

from manipplan.timing import TimingOptions, retime


@pytest.fixture(scope="module")
def lib():  # noqa: ANN201
    from manipplan.collision import native

    lib = native.library()
    if lib is None:
        pytest.skip(f"compiled library unavailable: {native.status().reason}")
    return lib


def _trajectory(seed: int, n: int):  # noqa: ANN202
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.normal(size=(int(rng.integers(2, 9)), n)) * 0.5, axis=0)
    opts = TimingOptions(stop_angle_deg=float(rng.choice([30.0, 179.0])))
    return retime(path, rng.uniform(0.5, 2.0, n), rng.uniform(1.0, 8.0, n),
                  joint_names=[f"j{k}" for k in range(n)], options=opts)


@pytest.mark.parametrize("seed", range(8))
def test_compiled_samples_equal_numpy(lib, seed: int, monkeypatch: pytest.MonkeyPatch) -> None:  # noqa: ANN001
    traj = _trajectory(seed, 3 + seed % 5)
    T = traj.duration
    rng = np.random.default_rng(100 + seed)
    ts = np.concatenate([np.linspace(-0.2, T + 0.2, 1777), traj._t, rng.uniform(0, T, 300), [0.0, T, -0.0]])
    from manipplan.collision.native import samples

    calls: list[int] = []
    real = samples.sample_timed
    monkeypatch.setattr(samples, "sample_timed", lambda *a: calls.append(1) or real(*a))
    got = traj._path_samples(ts, positions=True)
    assert calls  # the compiled pass answered
    monkeypatch.setenv("MANIPPLAN_NATIVE_SAMPLES", "0")
    want = traj._path_samples(ts, positions=True)
    for a, b in zip(got, want, strict=True):
        assert a.shape == b.shape and np.array_equal(a, b)
    s, q, qd, qdd = got
    assert np.all(qd[ts > T] == 0) and np.all(qdd[ts < 0] == 0)  # at rest beyond the ends
    assert np.allclose(q[ts > T], traj.waypoints[-1], atol=1e-9) and np.allclose(q[ts < 0], traj.waypoints[0], atol=1e-9)


def test_uniform_samples_use_the_same_values(lib, monkeypatch: pytest.MonkeyPatch) -> None:  # noqa: ANN001
    traj = _trajectory(3, 6)
    t, q, qd, qdd = traj.uniform_samples(1000.0, positions=False)
    assert q is None
    _, q2, _, _ = traj.uniform_samples(1000.0, positions=True)  # positions added to the cache
    monkeypatch.setenv("MANIPPLAN_NATIVE_SAMPLES", "0")
    fresh = _trajectory(3, 6)
    t3, q3, qd3, qdd3 = fresh.uniform_samples(1000.0)
    assert np.array_equal(t, t3) and np.array_equal(q2, q3) and np.array_equal(qd, qd3) and np.array_equal(qdd, qdd3)
