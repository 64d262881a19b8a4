"""Hand-built lifetimes-table rows for metric tests."""

from timegen.lifetimes import encode_series


def lifetime_row(agent="a", horizon=100, lifespan=100, censored=False, steps=None, returns=None,
                 **overrides):  # fmt: skip
    """One CartPole row: C(t) sampled at ``steps`` (default: only the lifespan, C = L)."""
    steps = [lifespan] if steps is None else steps
    returns = [float(lifespan)] if returns is None else returns
    return {
        "agent": agent,
        "env_id": "timegen/CartPole-v1",
        "horizon": horizon,
        "run": 0,
        "seed": 0,
        "episode": 0,
        "max_lifetime": 10_000_000,
        "lifespan": lifespan,
        "terminated": not censored,
        "censored": censored,
        "diverged": False,
        "diverged_at": -1,
        "error": "",
        "total_return": returns[-1],
        "return_within_h": 0.0,
        "return_beyond_h": 0.0,
        "checkpoint_steps": encode_series(steps),
        "checkpoint_returns": encode_series(returns),
        **overrides,
    }
