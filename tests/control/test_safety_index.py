"""The safety index and its derivatives against finite differences along exact trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from proact.control.safety_index import (
    SafetyIndex,
    coasting_point_acceleration,
    evaluate_pairs,
    robust_terms,
)
from proact.geometry import Capsules
from proact.robot import pair_distances
from tests.control.scenes import BODY, Q_HOME, container_robot, worker_keypoints

ROBOT = container_robot()
LAM = 0.2


def _scene(seed: int):
    """Robot state, control, and a worker whose capsule end points move with constant accel."""
    rng = np.random.default_rng(seed)
    q = Q_HOME + rng.uniform(-0.3, 0.3, ROBOT.dof)
    dq = rng.uniform(-1.0, 1.0, ROBOT.dof)
    u = rng.uniform(-3.0, 3.0, ROBOT.dof)
    caps = BODY.capsules(worker_keypoints(1.0 + 0.1 * rng.uniform(), 0.1 * rng.uniform(-1, 1)))
    m = len(caps)
    va, vb = rng.uniform(-0.5, 0.5, (m, 3)), rng.uniform(-0.5, 0.5, (m, 3))
    aa, ab = rng.uniform(-2, 2, (m, 3)), rng.uniform(-2, 2, (m, 3))
    return q, dq, u, caps, va, vb, aa, ab


def _at(t, q, dq, u, caps, va, vb, aa, ab):
    """The exact state at time t [s] under constant u and constant human accelerations."""
    qt = q + dq * t + 0.5 * u * t**2
    dqt = dq + u * t
    ct = Capsules(
        caps.a + va * t + 0.5 * aa * t**2,
        caps.b + vb * t + 0.5 * ab * t**2,
        caps.radius,
        caps.names,
    )
    return qt, dqt, ct, va + aa * t, vb + ab * t


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_evaluation_matches_pair_distances(seed: int) -> None:
    """The fused evaluation gives pair_distances' distances, normals, witnesses and gradients,
    and witness-point Jacobians."""
    q, dq, _, caps, va, vb, _, _ = _scene(seed)
    p = evaluate_pairs(ROBOT, q, dq, caps, va, vb)
    ref = pair_distances(ROBOT, q, caps)
    np.testing.assert_allclose(p.D, ref.dist, atol=1e-12)
    np.testing.assert_allclose(p.normal, ref.normal, atol=1e-12)
    np.testing.assert_allclose(p.grad, ref.grad, atol=1e-12)
    np.testing.assert_allclose(p.J_points, ref.J_points, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_distance_rate_matches_finite_difference(seed: int) -> None:
    """Ddot = g.dq - n.v_h equals the central difference of D along the motion (all pairs)."""
    q, dq, u, caps, va, vb, aa, ab = _scene(seed)
    p0 = evaluate_pairs(ROBOT, q, dq, caps, va, vb)
    h = 1e-6
    Dp = pair_distances(ROBOT, *_at(h, q, dq, u, caps, va, vb, aa, ab)[0:3:2]).dist
    Dm = pair_distances(ROBOT, *_at(-h, q, dq, u, caps, va, vb, aa, ab)[0:3:2]).dist
    np.testing.assert_allclose(p0.Ddot, (Dp - Dm) / (2 * h), atol=1e-6)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_phi_dot_matches_finite_difference_along_trajectory(seed: int) -> None:
    """phi_dot(u, n.a_h) with the finite-difference drift equals d phi / dt along the exact
    trajectory with joint acceleration u and accelerating human end points, for every pair."""
    q, dq, u, caps, va, vb, aa, ab = _scene(seed)
    idx = SafetyIndex(ROBOT, LAM)
    d_min = np.full(len(caps), 0.35)
    p0 = idx.pairs(q, dq, caps, va, vb)
    drift = idx.compute_drift(q, dq, caps, va, vb, p0)
    # Human witness acceleration along the normal (the witness parameter t of each pair).
    pd = pair_distances(ROBOT, q, caps)
    axis_pt = pd.pb - caps.radius[None, :, None] * pd.normal
    d = caps.b - caps.a
    t = np.clip(np.einsum("nmi,mi->nm", axis_pt - caps.a[None], d) / (d * d).sum(1), 0, 1)
    a_h = aa[None] + t[..., None] * (ab - aa)[None]
    a_normal = np.einsum("nmi,nmi->nm", pd.normal, a_h)
    predicted = idx.phi_dot(p0, drift, u, a_normal)

    def phi(tau: float) -> np.ndarray:
        qt, dqt, ct, vat, vbt = _at(tau, q, dq, u, caps, va, vb, aa, ab)
        p = evaluate_pairs(ROBOT, qt, dqt, ct, vat, vbt)
        return idx.compute_barrier(p.D, p.Ddot, d_min)

    h = 1e-5
    fd = (phi(h) - phi(-h)) / (2 * h)
    np.testing.assert_allclose(predicted, fd, atol=2e-4 * (1 + np.abs(fd).max()))


def test_first_order_drift_misses_velocity_terms() -> None:
    """With drift="none" (c = 0) phi_dot is off on a fast-turning arm; the default is not."""
    q, dq, u, caps, va, vb, _, _ = _scene(5)
    dq = 3.0 * dq
    full = SafetyIndex(ROBOT, LAM)
    none = SafetyIndex(ROBOT, LAM, drift="none")
    p0 = full.pairs(q, dq, caps, va, vb)
    d_min = np.full(len(caps), 0.35)
    zero = np.zeros((len(caps), 3))

    def phi(tau: float) -> np.ndarray:
        qt, dqt, ct, vat, vbt = _at(tau, q, dq, u, caps, va, vb, zero, zero)
        p = evaluate_pairs(ROBOT, qt, dqt, ct, vat, vbt)
        return full.compute_barrier(p.D, p.Ddot, d_min)

    fd = (phi(1e-5) - phi(-1e-5)) / 2e-5
    err_full = np.abs(full.phi_dot(p0, full.compute_drift(q, dq, caps, va, vb, p0), u) - fd)
    err_none = np.abs(none.phi_dot(p0, none.compute_drift(q, dq, caps, va, vb, p0), u) - fd)
    assert err_full.max() < 1e-3
    assert err_none.max() > 100 * err_full.max()


def test_jacobian_is_minus_lambda_gradient() -> None:
    """d phi_dot / d u = -lambda g: phi_dot is affine in u with that slope."""
    q, dq, u, caps, va, vb, _, _ = _scene(7)
    idx = SafetyIndex(ROBOT, LAM)
    p0 = idx.pairs(q, dq, caps, va, vb)
    c = idx.compute_drift(q, dq, caps, va, vb, p0)
    du = np.random.default_rng(0).normal(size=ROBOT.dof)
    diff = idx.phi_dot(p0, c, u + du) - idx.phi_dot(p0, c, u)
    np.testing.assert_allclose(
        diff, np.einsum("nmd,d->nm", idx.compute_jacobian(p0), du), atol=1e-12
    )


def test_robust_bounds_contain_perturbed_truth() -> None:
    """Every human within pos_bound / vel_bound of the estimate has D and Ddot inside the
    robust intervals (sampled perturbations of every capsule end point)."""
    rng = np.random.default_rng(3)
    q, dq, _, caps, va, vb, _, _ = _scene(3)
    m = len(caps)
    eps_p, eps_v = np.full(m, 0.03), np.full(m, 0.2)
    p0 = evaluate_pairs(ROBOT, q, dq, caps, va, vb)
    rt = robust_terms(p0, dq, va, vb, eps_p, eps_v)

    def ball(shape: tuple[int, ...], r: float) -> np.ndarray:
        x = rng.normal(size=shape)
        x /= np.linalg.norm(x, axis=-1, keepdims=True)
        return x * r * rng.uniform(0, 1, (*shape[:-1], 1)) ** (1 / 3)

    for _ in range(60):
        true = Capsules(
            caps.a + ball((m, 3), 0.03), caps.b + ball((m, 3), 0.03), caps.radius, caps.names
        )
        p = evaluate_pairs(ROBOT, q, dq, true, va + ball((m, 3), 0.2), vb + ball((m, 3), 0.2))
        assert (p.D >= rt.D_lo - 1e-12).all() and (p.D <= rt.D_hi + 1e-12).all()
        assert (p.Ddot >= rt.Ddot_lo - 1e-9).all() and (p.Ddot <= rt.Ddot_hi + 1e-9).all()


def test_barrier_formula() -> None:
    """phi = d_min^2 - D^2 - lambda Ddot, per human column d_min."""
    idx = SafetyIndex(ROBOT, 0.5)
    D = np.array([[0.3, 0.5]])
    Ddot = np.array([[-1.0, 0.2]])
    phi = idx.compute_barrier(D, Ddot, np.array([0.35, 0.4]))
    np.testing.assert_allclose(phi, [[0.35**2 - 0.09 + 0.5, 0.16 - 0.25 - 0.1]])


def test_bad_parameters_raise() -> None:
    with pytest.raises(ValueError, match="lambda"):
        SafetyIndex(ROBOT, -1.0)
    with pytest.raises(ValueError, match="fd_step"):
        SafetyIndex(ROBOT, 0.1, fd_step=0.0)


def _coasting_scene(seed: int):
    """A random arm state (joints within +-1 rad of home, speeds up to 1.5 rad/s) and a worker
    whose capsule end points move at random constant velocities."""
    rng = np.random.default_rng(seed)
    q = Q_HOME + rng.uniform(-1.0, 1.0, ROBOT.dof)
    dq = rng.uniform(-1.5, 1.5, ROBOT.dof)
    caps = BODY.capsules(worker_keypoints(0.8 + 0.4 * rng.uniform(), 0.3 * rng.uniform(-1, 1)))
    m = len(caps)
    return q, dq, caps, rng.uniform(-0.5, 0.5, (m, 3)), rng.uniform(-0.5, 0.5, (m, 3))


@pytest.mark.parametrize("seed", range(12))
def test_analytic_drift_matches_central_difference(seed: int) -> None:
    """The closed-form drift equals the central difference of Ddot along the coasting motion
    (q + tau dq, human end points + tau v) for every pair, to ~1e-6 relative."""
    q, dq, caps, va, vb = _coasting_scene(seed)
    idx = SafetyIndex(ROBOT, LAM)
    assert idx.drift_method == "analytic"
    p0 = idx.pairs(q, dq, caps, va, vb)
    c = idx.compute_drift(q, dq, caps, va, vb, p0)
    h = 1e-5

    def ddot(tau: float) -> np.ndarray:
        ct = Capsules(caps.a + tau * va, caps.b + tau * vb, caps.radius, caps.names)
        return evaluate_pairs(ROBOT, q + tau * dq, dq, ct, va, vb).Ddot

    fd = (ddot(h) - ddot(-h)) / (2 * h)
    np.testing.assert_allclose(c, fd, rtol=1e-6, atol=1e-5)


def test_analytic_drift_matches_forward_difference_option() -> None:
    """drift="analytic" and the former drift="finite_difference" (h = 1e-6 s) agree within the
    latter's truncation error, also for a column subset, and the row form equals the grid."""
    q, dq, caps, va, vb = _coasting_scene(100)
    ana = SafetyIndex(ROBOT, LAM)
    fdi = SafetyIndex(ROBOT, LAM, drift="finite_difference")
    p0 = ana.pairs(q, dq, caps, va, vb)
    cols = np.array([1, 4, 6])
    c_a = ana.compute_drift(q, dq, caps, va, vb, p0, cols)
    c_f = fdi.compute_drift(q, dq, caps, va, vb, p0, cols)
    assert c_a.shape == c_f.shape == (ROBOT.n_capsules, 3)
    np.testing.assert_allclose(c_a, c_f, atol=1e-3)
    pairs, geo = ana.evaluate(q, dq, caps, va, vb)
    ii = np.array([0, 3, 8, 8])
    jj = np.array([4, 1, 6, 1])
    rows = ana.drift_rows(pairs, geo, dq, va, vb, ii, jj)
    full = ana.compute_drift(q, dq, caps, va, vb, p0)
    np.testing.assert_allclose(rows, full[ii, jj], rtol=1e-12, atol=1e-12)


def test_analytic_drift_of_point_capsules_and_clamped_ends() -> None:
    """Spheres (zero-length human capsules: parameter fixed at 0) and pairs whose closest points
    sit at segment ends still match the central difference."""
    q, dq, caps, va, _ = _coasting_scene(200)
    pts = Capsules(caps.a, caps.a, caps.radius, caps.names)  # every human part a sphere
    idx = SafetyIndex(ROBOT, LAM)
    p0 = idx.pairs(q, dq, pts, va, va)
    assert (p0.t == 0.0).all()
    c = idx.compute_drift(q, dq, pts, va, va, p0)
    h = 1e-5

    def ddot(tau: float) -> np.ndarray:
        ct = Capsules(pts.a + tau * va, pts.b + tau * va, pts.radius, pts.names)
        return evaluate_pairs(ROBOT, q + tau * dq, dq, ct, va, va).Ddot

    np.testing.assert_allclose(c, (ddot(h) - ddot(-h)) / (2 * h), rtol=1e-6, atol=1e-5)


def test_drift_scenes_cover_every_parameter_case() -> None:
    """The random scenes above hold pairs with both, only the robot's, only the human's and
    neither closest-point parameter interior (the four cases of the closed form)."""
    idx = SafetyIndex(ROBOT, LAM)
    seen = np.zeros(4, dtype=int)
    for seed in range(12):
        q, dq, caps, va, vb = _coasting_scene(seed)
        pairs, geo = idx.evaluate(q, dq, caps, va, vb)
        fs = (geo.s > 0) & (geo.s < 1)
        ft = (pairs.t > 0) & (pairs.t < 1)
        seen += [(fs & ft).sum(), (fs & ~ft).sum(), (~fs & ft).sum(), (~fs & ~ft).sum()]
    assert (seen > 0).all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_coasting_point_acceleration_matches_central_difference(seed: int) -> None:
    """The acceleration of capsule end points (material points) along q(t) = q + t dq equals
    the second central difference of their positions."""
    rng = np.random.default_rng(seed)
    q = Q_HOME + rng.uniform(-0.5, 0.5, ROBOT.dof)
    dq = rng.uniform(-1.0, 1.0, ROBOT.dof)
    kin = ROBOT.capsule_kinematics(q)
    acc = coasting_point_acceleration(ROBOT, kin.J, kin.support, dq, kin.a)
    h = 1e-4
    up = ROBOT.capsules(q + h * dq).a
    dn = ROBOT.capsules(q - h * dq).a
    mid = ROBOT.capsules(q).a
    np.testing.assert_allclose(acc, (up - 2 * mid + dn) / h**2, atol=2e-5)
