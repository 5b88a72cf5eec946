"""The compiled pair kernel equals the NumPy evaluation bit for bit (`proact.control._pair_kernel`).

The reference is `safety_index._evaluate_numpy` (NumPy's calls, as before the kernel); the
kernel must give the same bytes for every output (distances, normals, parameters, witness
Jacobians, gradients, the rate Ddot and the drift geometry), over random arm states and humans
including degenerate capsules: zero-length segments (spheres), parallel and crossing axes,
exact zeros in the coordinates (signed zeros), and capsules in contact.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from proact.control import SSA, RobotState, _pair_kernel
from proact.control import safety_index as si
from proact.control.base import FilterInfo
from proact.human.safety_spec import SafetySpec
from proact.sim import Scenario
from proact.sim.build import safety_spec

from .scenes import Q_HOME, container_robot, estimate, worker_keypoints

pytestmark = pytest.mark.skipif(not _pair_kernel.available(), reason="numba not installed")

ROBOT = container_robot()


def _both(
    q: np.ndarray, dq: np.ndarray, a2: np.ndarray, b2: np.ndarray, r2: np.ndarray,
    va: np.ndarray, vb: np.ndarray,
) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]] | None:  # fmt: skip
    kin = ROBOT.capsule_kinematics(q)
    got = _pair_kernel.evaluate_arrays(
        kin.a, kin.b, kin.radius, a2, b2, r2, kin.J, kin.support, va, vb
    )
    if got is None:
        return None
    pairs, geo = si._evaluate_full(ROBOT, q, dq, a2, b2, r2, va, vb)
    ref_pairs, ref_geo = si._evaluate_numpy(kin, dq, a2, b2, r2, va, vb)
    return (*pairs, *geo), (*ref_pairs, *ref_geo)


def _assert_identical(out: tuple[np.ndarray, ...], ref: tuple[np.ndarray, ...]) -> None:
    names = [*si.PairState._fields, *si.PairGeometry._fields]
    for name, x, y in zip(names, out, ref, strict=True):
        assert x.shape == y.shape, name
        assert x.dtype == y.dtype, name
        assert x.tobytes() == y.tobytes(), f"{name} differs: max |diff| {np.max(np.abs(x - y))}"


coord = st.one_of(
    st.floats(-1.2, 1.2, allow_nan=False, allow_infinity=False),
    st.sampled_from([0.0, -0.0, 0.5, -0.5]),
)


@st.composite
def humans(draw: st.DrawFn) -> tuple[np.ndarray, ...]:
    m = draw(st.integers(1, 14))
    pts = np.array(draw(st.lists(coord, min_size=6 * m, max_size=6 * m))).reshape(m, 2, 3)
    a2 = np.ascontiguousarray(pts[:, 0])
    b2 = np.ascontiguousarray(pts[:, 1])
    kind = draw(st.lists(st.sampled_from(["free", "sphere", "parallel"]), min_size=m, max_size=m))
    for j, k in enumerate(kind):
        if k == "sphere":
            b2[j] = a2[j]
        elif k == "parallel" and j > 0:
            b2[j] = a2[j] + (b2[0] - a2[0])
    r2 = np.array(draw(st.lists(st.floats(0.0, 0.2), min_size=m, max_size=m)))
    v = np.array(draw(st.lists(st.floats(-2.0, 2.0), min_size=6 * m, max_size=6 * m)))
    return a2, b2, r2, v[: 3 * m].reshape(m, 3), v[3 * m :].reshape(m, 3)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    h=humans(),
    q=st.lists(st.floats(-3.0, 3.0), min_size=7, max_size=7),
    dq=st.lists(st.one_of(st.floats(-1.5, 1.5), st.just(0.0)), min_size=7, max_size=7),
)
def test_kernel_equals_numpy_bit_for_bit(h: tuple[np.ndarray, ...], q: list, dq: list) -> None:
    """Every output of the kernel has the reference's bytes (random arms and humans)."""
    both = _both(np.array(q), np.array(dq), *h)
    if both is not None:  # None: axes touch, the caller takes the NumPy path
        _assert_identical(*both)


def test_kernel_equals_numpy_on_the_worker_scene() -> None:
    """The co-assembly scene of the control tests, with the worker close to the container, and
    the robot's own capsules as the human (coincident capsules: the axes touch -> None)."""
    rng = np.random.default_rng(3)
    for x0 in (0.35, 0.5, 0.8):
        h = estimate(worker_keypoints(x0), np.array([-0.8, 0.1, 0.0]))
        c = h.capsules
        for _ in range(20):
            q = Q_HOME + rng.normal(scale=0.3, size=7)
            dq = rng.normal(scale=0.5, size=7)
            both = _both(q, dq, c.a, c.b, c.radius, h.vel_a, h.vel_b)
            assert both is not None
            _assert_identical(*both)
    kin = ROBOT.capsule_kinematics(Q_HOME)
    z = np.zeros_like(kin.a)
    assert _both(Q_HOME, np.zeros(7), kin.a, kin.b, kin.radius, z, z) is None


def test_switch_names_the_variable(monkeypatch: pytest.MonkeyPatch) -> None:
    """A bad PROACT_PAIR_KERNEL value is an error naming the variable; "numpy" selects the
    reference."""
    monkeypatch.setenv("PROACT_PAIR_KERNEL", "fortran")
    with pytest.raises(ValueError, match="PROACT_PAIR_KERNEL"):
        _pair_kernel._wanted()
    monkeypatch.setenv("PROACT_PAIR_KERNEL", "numpy")
    assert _pair_kernel._wanted() is False
    monkeypatch.setenv("PROACT_PAIR_KERNEL", "numba")
    assert _pair_kernel._wanted() is True


_SHIPPED_SPEC = safety_spec(Scenario.preset("table1"), "right")


def _reference(monkeypatch: pytest.MonkeyPatch) -> None:
    """Switch every compiled path off (as PROACT_PAIR_KERNEL=numpy does at start-up)."""
    monkeypatch.setattr(_pair_kernel, "_get", lambda: None)


def _bits(info: FilterInfo) -> tuple[object, ...]:
    """The info's fields, floats by their bytes (so -0.0 != 0.0 and NaN == NaN)."""
    return tuple(
        np.float64(v).tobytes() if isinstance(v, float) else v for v in dataclasses.astuple(info)
    )


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    x0=st.floats(0.25, 1.3),
    y0=st.floats(-0.4, 0.4),
    v=st.lists(st.floats(-1.5, 1.5), min_size=3, max_size=3),
    dq=st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7),
    dqz=st.lists(st.booleans(), min_size=7, max_size=7),
    u=st.lists(st.floats(-8.0, 8.0), min_size=7, max_size=7),
    jitter=st.lists(st.floats(-0.4, 0.4), min_size=7, max_size=7),
    bound=st.sampled_from([0.0, 0.05, 0.3]),
)
@pytest.mark.parametrize("spec_name", ["paper", "shipped"])
def test_screened_filter_equals_reference(
    spec_name: str,
    x0: float,
    y0: float,
    v: list,
    dq: list,
    dqz: list,
    u: list,
    jitter: list,
    bound: float,
) -> None:
    """SSA's tick with the compiled screens gives the reference's command and info bit for bit
    (idle ticks, approach rows, candidate rows near activation, the table rows), with the
    paper's specification and with the shipped one (the free hand's speed margin, which the
    compiled index has not: the screen must step aside when a margin can be > 0)."""
    mp = pytest.MonkeyPatch()
    spec = SafetySpec.default() if spec_name == "paper" else _SHIPPED_SPEC
    state = RobotState(Q_HOME + np.array(jitter), np.where(dqz, 0.0, dq))
    human = estimate(worker_keypoints(x0, y0), np.array(v), pos_bound=bound, vel_bound=bound)
    fast = SSA(ROBOT, spec)
    out = fast.filter(state, human, np.array(u), 0.03)
    try:
        _reference(mp)
        ref = SSA(ROBOT, spec).filter(state, human, np.array(u), 0.03)
    finally:
        mp.undo()
    assert out[0].tobytes() == ref[0].tobytes()
    assert _bits(out[1]) == _bits(ref[1])


@settings(max_examples=300, deadline=None)
@given(
    k=st.integers(1, 12),
    data=st.data(),
    tol=st.sampled_from([0.0, 1e-9, 1e-6]),
)
def test_box_check_only_claims_what_the_reference_finds(
    k: int, data: st.DataObject, tol: float
) -> None:
    """`box_meets_rows` True implies that every normalised row violation, computed as
    `solve_projection` computes it, is <= tol, and that no row is a zero-gradient row;
    rows built to sit at the threshold (violation ~ tol) are not claimed."""
    G = np.array(data.draw(st.lists(st.floats(-2.0, 2.0), min_size=7 * k, max_size=7 * k)))
    G = G.reshape(k, 7)
    u = np.array(data.draw(st.lists(st.floats(-5.0, 5.0), min_size=7, max_size=7)))
    slack = np.array(
        data.draw(
            st.lists(st.sampled_from([-1.0, -1e-9, 0.0, 1e-13, 1e-6]), min_size=k, max_size=k)
        )
    )
    h = G @ u - slack  # violation ~ slack (+/- rounding)
    if _pair_kernel.box_meets_rows(G, h, u, tol):
        norm = np.sqrt(np.vecdot(G, G))
        assert (norm > 1e-9).all()
        assert ((G / norm[:, None]) @ u - h / norm <= tol).all()


@settings(max_examples=200, deadline=None)
@given(
    pts=st.lists(coord, min_size=12, max_size=60).filter(lambda x: len(x) % 6 == 0),
    lift=st.data(),
)
def test_lowest_and_reach_equals_numpy(pts: list, lift: st.DataObject) -> None:
    """The two numbers of the table screen equal NumPy's expressions (as numbers: the sign of a
    zero minimum may differ, which the screen's comparisons cannot see)."""
    p = np.array(pts).reshape(-1, 2, 3)
    a, b = p[:, 0].copy(), p[:, 1].copy()
    n = a.shape[0]
    lf = np.array(
        lift.draw(
            st.lists(st.one_of(st.floats(0.0, 0.2), st.just(-np.inf)), min_size=n, max_size=n)
        )
    )
    got = _pair_kernel.lowest_and_reach(a, b, lf)
    assert got is not None
    low = np.minimum(a[:, 2], b[:, 2])
    low -= lf
    assert got[0] == float(low.min())
    assert got[1] == max(float(np.abs(a).max()), float(np.abs(b).max()))


def test_screen_steps_aside_where_the_speed_margin_makes_rows() -> None:
    """A worker coming at the arm at 1.5 m/s, at distances where the shipped free-hand speed
    margin turns pairs into rows that the index without it would not have: the screened tick
    equals the reference there (the compiled index has no margin, so it must not be used)."""
    mp = pytest.MonkeyPatch()
    no_margin = SafetySpec.default()
    state = RobotState(Q_HOME.copy(), np.zeros(7))
    differs = 0
    for x0 in np.linspace(1.2, 1.7, 21):  # the body far, the free hand nearest
        human = estimate(worker_keypoints(float(x0), 0.0), np.array([-1.5, 0.0, 0.0]))
        u = np.zeros(7)
        out = SSA(ROBOT, _SHIPPED_SPEC).filter(state, human, u, 0.03)
        try:
            _reference(mp)
            ref = SSA(ROBOT, _SHIPPED_SPEC).filter(state, human, u, 0.03)
            plain = SSA(ROBOT, no_margin).filter(state, human, u, 0.03)
        finally:
            mp.undo()
        assert out[0].tobytes() == ref[0].tobytes()
        assert _bits(out[1]) == _bits(ref[1])
        differs += ref[1].n_active != plain[1].n_active
    assert differs > 0  # the margin made rows somewhere in the sweep
