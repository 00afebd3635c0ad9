"""TOPP-RA's passes as plain loops (manipplan.timing.toppra_passes) give toppra's own answer, bit
for bit: the same stage LPs in the same order."""

from __future__ import annotations

import numpy as np
import pytest

from manipplan.timing.prepare import GeometryRefused
from manipplan.timing.spline import not_a_knot
from manipplan.timing.toppra_passes import GATE_EVERY, lean_toppra_class
from manipplan.timing.toppra_piece import _cached_kinematic_constraints, _toppra


def _piece(rng: np.random.Generator, n: int, k: int) -> tuple[object, float]:
    knots = np.cumsum(rng.normal(size=(k, n)) * 0.3, axis=0)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(knots, axis=0), axis=1))])
    return not_a_knot(s, knots), float(s[-1])


def _torque(n: int, effort: float) -> object:
    """A torque constraint: a constant inertia, a velocity coupling and a pose-dependent load."""
    _toppra()
    import toppra.constraint as tcon

    M = np.diag(np.linspace(2.0, 0.5, n)) + 0.1
    def inv_dyn(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        return M @ qdd + 0.3 * qd * np.abs(qd) + 4.0 * np.sin(q)

    e = np.full(n, effort)
    return tcon.JointTorqueConstraint(inv_dyn, np.column_stack([-e, e]), np.zeros(n),
                                      discretization_scheme=tcon.DiscretizationType.Interpolation)


def _both(constraints: list, path: object, grid: np.ndarray, gate: object = None) -> tuple:
    toppra = _toppra()
    lean = lean_toppra_class()
    assert lean is not None, "the installed toppra is the 0.6 layout pyproject pins"
    out = []
    for cls in (toppra.algorithm.TOPPRA, lean):
        inst = cls(constraints, path, gridpoints=grid, solver_wrapper="seidel", parametrizer="ParametrizeConstAccel")
        if cls is lean:
            inst.gate = gate
        res = inst.compute_parameterization(0.0, 0.0, return_data=True)
        out.append((res, inst.problem_data.return_code))
    return out[0], out[1]


def _assert_same(a: tuple, b: tuple) -> None:
    (ra, code_a), (rb, code_b) = a, b
    assert code_a == code_b
    for x, y in zip(ra, rb, strict=True):
        if x is None or y is None:
            assert x is None and y is None
        else:
            assert x.shape == y.shape and np.array_equal(x, y, equal_nan=True)


@pytest.mark.parametrize("seed", range(12))
def test_lean_passes_equal_toppra_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    path, length = _piece(rng, n, int(rng.integers(2, 12)))
    vlim, alim = rng.uniform(0.3, 3.0, n), rng.uniform(1.0, 15.0, n)
    cons = list(_cached_kinematic_constraints(vlim.tobytes(), alim.tobytes(), n))
    if seed % 3 == 0:
        cons.append(_torque(n, 12.0))
    grid = np.linspace(0.0, length, int(rng.integers(5, 160)))
    stock, lean = _both(cons, path, grid)
    _assert_same(stock, lean)
    assert stock[1].name == "Ok"
    sd = lean[0][1]
    assert sd[0] == 0.0 and sd[-1] < 1e-6 and np.all(sd[1:-1] > 0)  # rest to rest, moving between


def test_lean_passes_equal_toppra_when_uncontrollable() -> None:
    """A load the effort limit cannot hold: both say FailUncontrollable, with the same sets."""
    rng = np.random.default_rng(3)
    n = 3
    path, length = _piece(rng, n, 4)
    vlim, alim = np.full(n, 1.0), np.full(n, 5.0)
    cons = [*_cached_kinematic_constraints(vlim.tobytes(), alim.tobytes(), n), _torque(n, 0.5)]
    stock, lean = _both(cons, path, np.linspace(0.0, length, 40))
    assert stock[1].name == "FailUncontrollable"
    _assert_same(stock, lean)


def test_gate_stops_the_passes() -> None:
    """The gate is asked every GATE_EVERY stages; its first no raises GeometryRefused."""
    rng = np.random.default_rng(5)
    n = 4
    path, length = _piece(rng, n, 5)
    cons = list(_cached_kinematic_constraints(np.full(n, 1.0).tobytes(), np.full(n, 4.0).tobytes(), n))
    grid = np.linspace(0.0, length, 60)
    asked: list[int] = []

    def gate() -> bool:
        asked.append(1)
        return len(asked) < 5

    with pytest.raises(GeometryRefused):
        _both(cons, path, grid, gate)
    assert len(asked) == 5
    always: list[int] = []
    stock, lean = _both(cons, path, grid, lambda: always.append(1) or True)
    _assert_same(stock, lean)  # a gate that says yes changes nothing
    stages = len(grid) - 1
    assert len(always) == 2 * (stages // GATE_EVERY)  # backward and forward passes


def test_gate_asked_before_the_limit_check(monkeypatch: pytest.MonkeyPatch) -> None:
    """A geometry refused once TOPP-RA has solved its pieces is not limit-checked at 1 kHz."""
    import dataclasses

    from manipplan.timing import topp
    from manipplan.timing.options import TimingOptions
    from manipplan.timing.prepare import _prepare

    rng = np.random.default_rng(11)
    n = 3
    path = np.cumsum(rng.normal(size=(5, n)) * 0.4, axis=0)
    prob = _prepare(path, np.full(n, 1.0), np.full(n, 3.0), [f"j{i}" for i in range(n)], TimingOptions(), None, None)
    solved: list[bool] = []
    checked: list[bool] = []
    real_solve, real_check = topp._solve_missing, topp._check

    def solve(*a: object) -> None:
        real_solve(*a)  # type: ignore[arg-type]
        solved.append(True)

    monkeypatch.setattr(topp, "_solve_missing", solve)
    monkeypatch.setattr(topp, "_check", lambda *a: checked.append(True) or real_check(*a))
    with pytest.raises(GeometryRefused):
        topp._retime_problem(dataclasses.replace(prob, gate=lambda: not solved))
    assert solved and not checked
    traj = topp._retime_problem(dataclasses.replace(prob, gate=lambda: True))
    assert checked and traj.duration > 0 and traj.limits.ok
