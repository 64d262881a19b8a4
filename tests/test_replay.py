"""Isolated agents that step their own env copy, replayed by timegen (issue 26, part 5).

Every number comes from timegen's replay: honest agents score the rows of the env stepped
in timegen's process; lying agents and agents that fail mid-stream cannot change them.
"""

import re
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from tests.scripted.scripted_agents import Random
from tests.test_scoring import SCRIPTED, SMALL, submission
from timegen import replay
from timegen.envs.cartpole_replay import CartPoleReplay
from timegen.evaluate import AgentError, evaluate
from timegen.isolation import AgentProcess, build
from timegen.lifetimes import make_table, row_from_record
from timegen.protocol import TaskProtocol
from timegen.scoring import choose_executor, score_submission
from timegen.submission import load_submission

CARTPOLE = "timegen/CartPole-v1"
LYING = Path(__file__).parent / "replayed" / "lying_agents.py"
"""Agents that lie to the replay or fail mid-stream (copied next to ``scripted/``'s)."""
KW = {"env_id": CARTPOLE, "horizon": 100}
STEPPED = TaskProtocol(CARTPOLE, (100, 200), episodes=3, max_lifetime=3000, seed=7)
"""Lifetimes of the weak controller end by both causes and by the cap within it."""


@pytest.fixture
def stepped_in_timegen(monkeypatch):
    """No task offers a replay: every action crosses one round trip at a time (as before)."""
    monkeypatch.setattr(replay, "task_replay", lambda *args: None)


def _submission(tmp_path, entry_point, checkpoints='"100" = []', kwargs=""):
    """:func:`tests.test_scoring.submission` of any ``module:callable`` of ``scripted/`` or
    ``replayed/lying_agents.py``."""
    path = submission(tmp_path, "ENTRY", checkpoints, kwargs).path
    shutil.copy(LYING, path.parent / "agent")
    path.write_text(path.read_text().replace("scripted_agents:ENTRY", entry_point))
    return load_submission(path)


def _equal(a, b):
    assert a.columns.tolist() == b.columns.tolist()
    assert a.equals(b), a.compare(b) if a.shape == b.shape else (a.shape, b.shape)


@pytest.mark.parametrize(
    ("entry", "kwargs", "protocol"),
    [
        ("scripted_agents:random_agent", "", SMALL),
        ("scripted_agents:balancer", "", SMALL),
        pytest.param("lying_agents:honest_later", "", STEPPED, marks=pytest.mark.slow),
    ],
)
def test_replayed_scores_equal_the_env_stepped_in_timegen_row_for_row(
    tmp_path, monkeypatch, entry, kwargs, protocol
):
    sub = _submission(tmp_path, entry, '"100" = []\n"200" = []', kwargs)
    replayed = score_submission(sub, protocol=protocol)
    threaded = score_submission(sub, protocol=protocol, executor="thread", workers=2)
    monkeypatch.setattr(replay, "task_replay", lambda *args: None)
    stepped = score_submission(sub, protocol=protocol)
    assert replayed.error is None and stepped.error is None
    _equal(replayed.table, stepped.table)
    _equal(threaded.table, stepped.table)
    assert replayed.summary["headline"] == stepped.summary["headline"]
    if entry == "lying_agents:honest_later":  # long lifetimes, two ways of ending
        assert {"cart_position", "max_lifetime"} <= set(replayed.table["end"])


@pytest.mark.parametrize("actions", ["random", "left", "balance"])
def test_the_replay_gives_the_recorders_record_for_the_same_actions(actions):
    """Constructed action sequences through :class:`CartPoleReplay` in uneven chunks, against
    ``timegen/CartPole-v1`` stepped with them (terminated by the pole, by the cart, capped)."""
    rng = np.random.default_rng(3)
    env = gym.make(CARTPOLE, horizon=None, max_lifetime=400, training_horizon=50)
    replayed = CartPoleReplay(horizon=50, max_lifetime=400)
    for seed in (0, 1, 2):
        obs, _ = env.reset(seed=seed)
        replayed.start(seed)
        taken, info, done = [], {}, False
        while not done:
            if actions == "random":
                action = int(rng.integers(2))
            else:
                action = 0 if actions == "left" else int(obs[2] + 0.3 * obs[3] > 0)
            obs, _, terminated, truncated, info = env.step(action)
            taken.append(action)
            done = terminated or truncated
        chunks = np.array_split(np.array(taken, np.int64), 3)
        assert sum(replayed.feed(c) for c in chunks) == len(taken) and replayed.ended
        identity = {"agent": "a", "env_id": CARTPOLE, "horizon": 50, "run": 0, "seed": seed,
                    "episode": 0, "max_lifetime": 400}  # fmt: skip
        expected = make_table([row_from_record(info["timegen"], **identity)])
        _equal(make_table([row_from_record(replayed.record(), **identity)]), expected)
        assert replayed.feed(np.zeros(5, np.int64)) == 0  # nothing after the end


def test_the_ring_wraps_around_many_times():
    """A channel whose ring holds 256 actions carries lifetimes of 1000."""
    with AgentProcess([SCRIPTED], capacity=4096) as process:
        agent = build(process, "scripted_agents:balancer", KW, name="x")
        assert len(process.channel.action_ring()) == 256
        table = evaluate(agent, CARTPOLE, 100, episodes=3, seed=0, max_lifetime=1000)
    assert (table["lifespan"] == 1000).all() and table["censored"].all()


def _honest_random_lifespans(protocol):
    reference = evaluate(Random(), CARTPOLE, 100, episodes=protocol.episodes,
                         seed=protocol.seed, max_lifetime=protocol.max_lifetime)  # fmt: skip
    return reference["lifespan"].tolist()


def test_a_tampered_env_copy_cannot_lengthen_a_lifetime(tmp_path):
    """Its copy never terminates, so it streams actions to max_lifetime; the replay ends the
    lifetime where the pole falls, and the stream's disagreement is the agent's error."""
    sub = _submission(tmp_path, "lying_agents:immortal_copy")
    protocol = TaskProtocol(CARTPOLE, (100,), episodes=3, max_lifetime=5000, seed=0)
    result = score_submission(sub, protocol=protocol)
    row = result.table.iloc[-1]
    assert len(result.table) == 1 and row["end"] == "error" and not row["censored"]
    assert row["lifespan"] == _honest_random_lifespans(protocol)[0] < 100
    assert "disagrees with timegen's replay: actions after the lifetime ended" in result.error
    assert result.table["lifespan"].max() < 100


def test_an_agent_that_reports_its_own_lifespan_is_not_believed(tmp_path):
    """In its fifth ``act`` it writes END marks for every lifetime into the ring and replies
    OK with a lifespan of its own. No row takes its numbers. How it is caught depends on a
    race the agent does not control: timegen reads the forged marks (an error after the 4
    actions streamed), or sees its early OK (an error where the replay had got to), or the
    stream's own next writes replace the marks first (the honest replay of its actions).
    Every row before an error is the honest one, and the error row ends no later."""
    sub = _submission(tmp_path, "lying_agents:claims_lifespan")
    result = score_submission(sub, protocol=SMALL)
    table, honest = result.table, _honest_random_lifespans(SMALL)
    assert (table["lifespan"] < 1_000_000).all() and table["total_return"].max() < 1e6
    errors = table.index[table["end"] == "error"].tolist()
    if not errors:
        assert table["lifespan"].tolist() == honest
        return
    (at,) = errors
    assert at == len(table) - 1 and table["lifespan"].tolist()[:at] == honest[:at]
    row = table.iloc[at]
    # the early OK may come before any of its 4 actions was published: an error row at 0
    assert 0 <= row["lifespan"] <= honest[at] and not row["censored"]
    assert row["total_return"] == row["lifespan"]


@pytest.mark.parametrize("entry", ["lying_agents:immortal_batch", "lying_agents:claims_batch"])
def test_a_lying_batched_stream_gets_no_row_it_did_not_live(tmp_path, entry):
    """Batched streams (the agent offers ``batched(n)``): copies that never terminate, or END
    marks and an early OK written at step 5, give no lifetime longer than the honest replay
    of its actions; the first lifetime that disagrees is an error row."""
    sub = _submission(tmp_path, entry)
    protocol = TaskProtocol(CARTPOLE, (100,), episodes=3, max_lifetime=5000, seed=0)
    result = score_submission(sub, protocol=protocol)
    table, honest = result.table, _honest_random_lifespans(protocol)
    errors = table.index[table["end"] == "error"].tolist()
    if entry.endswith("immortal_batch"):  # always caught: its copies outlive the replay
        assert errors == [0] and "actions after the lifetime ended" in result.error
    if not errors:  # the stream's own writes replaced the forged marks in time
        assert table["lifespan"].tolist() == honest
        return
    (at,) = errors
    assert at == len(table) - 1 and table["lifespan"].tolist()[:at] == honest[:at]
    assert table.iloc[at]["lifespan"] <= honest[at] and not table.iloc[at]["censored"]


def test_the_default_path_is_replayed_and_forging_tests_fail_without_it(tmp_path, monkeypatch):
    """Where the env steps in timegen, the tampered copy is never used: the rows are honest
    and no error is raised (the forging cases above are the replay's to catch)."""
    monkeypatch.setattr(replay, "task_replay", lambda *args: None)
    sub = _submission(tmp_path, "lying_agents:immortal_copy")
    protocol = TaskProtocol(CARTPOLE, (100,), episodes=3, max_lifetime=5000, seed=0)
    result = score_submission(sub, protocol=protocol)
    assert result.error is None
    assert result.table["lifespan"].tolist() == _honest_random_lifespans(protocol)


@pytest.mark.parametrize(
    ("how", "message"),
    [
        ("raise", "raised AgentCrashed: ValueError: the agent broke on purpose"),
        ("exit", r"raised AgentCrashed: agent 'scripted': its process died during act "
                 r"\(exit code 3\)"),
        ("hang", "raised AgentTimeout: agent 'scripted' did not answer act within 1 s"),
    ],
)  # fmt: skip
def test_an_agent_that_fails_mid_stream_keeps_the_earlier_rows(tmp_path, how, message):
    kwargs = f'kwargs = {{ episode = 2, at = 150, how = "{how}" }}'
    protocol = TaskProtocol(CARTPOLE, (100,), episodes=4, max_lifetime=3000, seed=7)
    failing = _submission(tmp_path / "a", "lying_agents:fails_later", kwargs=kwargs)
    failing = score_submission(failing, protocol=protocol, step_timeout=1.0)
    honest = _submission(tmp_path / "b", "lying_agents:honest_later", kwargs=kwargs)
    honest = score_submission(honest, protocol=protocol)
    assert honest.error is None and len(failing.table) == 3
    _equal(failing.table.iloc[:2], honest.table.iloc[:2])
    row = failing.table.iloc[2]
    assert row["lifespan"] == 150 and row["end"] == "error" and not row["censored"]
    assert row["error"].startswith("agent 'scripted', episode 2, step 150: ")
    assert re.search(message, row["error"])


def test_an_invalid_action_in_the_stream_is_an_error_at_its_step():
    with AgentProcess([SCRIPTED]) as process:
        kwargs = {**KW, "what": "nan", "at": 30}
        agent = build(process, "scripted_agents:misbehaving", kwargs, name="m")
        with pytest.raises(AgentError) as caught:
            evaluate(agent, CARTPOLE, 100, episodes=2, seed=0, max_lifetime=300, name="m")
    assert str(caught.value) == (
        "agent 'm', episode 0, step 30: invalid action: expected an int in [0, 2), got nan"
    )
    assert caught.value.table["lifespan"].tolist() == [30]


def test_auto_picks_threads_for_replayed_agents_and_keeps_the_pool_for_reference_ones(tmp_path):
    third_party = submission(tmp_path, "balancer")
    assert choose_executor(third_party, runs=6, cores=4) == "thread"
    assert choose_executor(third_party, runs=6, cores=2) == "serial"
    assert choose_executor(third_party, runs=1, cores=4) == "serial"
    text = third_party.path.read_text().replace(CARTPOLE, "timegen/CartPole-LongPole-v1")
    third_party.path.write_text(text)
    assert choose_executor(load_submission(third_party.path), runs=6, cores=4) == "serial"
    reference = load_submission(SCRIPTED.parents[1] / "leaderboard/submissions/ann-oja-ff.toml")
    assert choose_executor(reference, runs=6, cores=4) == "process"
