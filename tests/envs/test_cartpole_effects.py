"""CartPole's physics kinds (timegen.envs.cartpole_effects): each changes exactly what it
says, at exactly the step it says; one step after T matches Gymnasium's equations written
out by hand with the changed constants."""

import math
from typing import ClassVar

import numpy as np
import pytest

from ..perturbation_checks import (
    CARTPOLE,
    PerturbationChecks,
    T,
    make,
)


class TestCartPoleKinds(PerturbationChecks):
    """Bit-identical up to T, different after, restored by reset."""

    SPECS: ClassVar = {
        "timegen/CartPole-v1": ["pole_length:scale=2", "pole_mass:scale=5", "force_mag:scale=0.5"]
    }


def test_a_cartpole_kind_refuses_other_envs():
    with pytest.raises(ValueError, match="needs a CartPole"):
        make("timegen/Hopper-v5", "pole_length:scale=2@3")


# ------------------------------------------------------------------- by hand


def cartpole_step(state, action, *, masspole=0.1, length=0.5, force_mag=10.0):
    """Gymnasium's CartPole Euler step, written out with the given constants."""
    gravity, masscart, tau = 9.8, 1.0, 0.02
    total_mass = masspole + masscart
    polemass_length = masspole * length
    x, x_dot, theta, theta_dot = state
    force = force_mag if action == 1 else -force_mag
    costheta, sintheta = math.cos(theta), math.sin(theta)
    temp = (force + polemass_length * theta_dot**2 * sintheta) / total_mass
    thetaacc = (gravity * sintheta - costheta * temp) / (
        length * (4.0 / 3.0 - masspole * costheta**2 / total_mass)
    )
    xacc = temp - polemass_length * thetaacc * costheta / total_mass
    return np.array(
        [x + tau * x_dot, x_dot + tau * xacc, theta + tau * theta_dot, theta_dot + tau * thetaacc]
    )


@pytest.mark.parametrize(
    ("spec", "constants", "fields"),
    [
        (
            "pole_length:scale=2",
            {"length": 1.0},
            {"length": 1.0, "polemass_length": 0.1, "masspole": 0.1, "total_mass": 1.1},
        ),
        (
            "pole_mass:scale=5",
            {"masspole": 0.5},
            {"masspole": 0.5, "total_mass": 1.5, "polemass_length": 0.25, "length": 0.5},
        ),
        ("force_mag:scale=0.5", {"force_mag": 5.0}, {"force_mag": 5.0, "length": 0.5}),
    ],
)
def test_cartpole_physics_change_by_hand(spec, constants, fields):
    env = make(CARTPOLE, f"{spec}@{T}")
    env.reset(seed=2)
    base = env.unwrapped
    untouched = {k: getattr(base, k) for k in ("gravity", "masscart", "tau", "force_mag")}
    for step in range(T):
        env.step(step % 2)
        if step < T - 1:
            assert (base.length, base.masspole, base.force_mag) == (0.5, 0.1, 10.0)
    for name, value in fields.items():
        assert getattr(base, name) == pytest.approx(value, rel=1e-15), name
    for name, value in untouched.items():
        if name not in constants:
            assert getattr(base, name) == value
    state = np.array(base.state, dtype=np.float64)
    obs, *_ = env.step(1)
    expected = cartpole_step(state, 1, **constants)
    np.testing.assert_allclose(np.array(base.state, dtype=np.float64), expected, rtol=1e-12)
    np.testing.assert_array_equal(obs, expected.astype(np.float32))
    unperturbed = cartpole_step(state, 1)
    assert np.abs(expected - unperturbed).max() > 1e-4
