"""Checkpoint round trip and the errors for truncated, corrupt and mismatched files."""

import json
import zipfile

import numpy as np
import pytest

from timegen.baselines import CheckpointError, load_checkpoint, make_agent, save_checkpoint
from timegen.baselines.parameters import PARAMETER_MAP


@pytest.fixture
def saved(tmp_path):
    agent = make_agent("snn-stdp", 4, 2, True, "rnn", "if", substeps=3)
    params = agent.init_params(np.random.default_rng(0))
    path = save_checkpoint(
        tmp_path / "agent.npz", agent, params, "timegen/CartPole-v1", 400, extra={"gen": 7}
    )
    return agent, params, path


def test_round_trip_is_exact(saved):
    agent, params, path = saved
    ck = load_checkpoint(path)
    np.testing.assert_array_equal(ck.params, params)
    assert ck.params.dtype == np.float64
    assert ck.spec == agent.spec
    assert (ck.env_id, ck.horizon, ck.extra) == ("timegen/CartPole-v1", 400, {"gen": 7})
    assert ck.timegen_version
    rebuilt = ck.make_agent()
    obs = np.array([0.01, -0.2, 0.03, 0.4], np.float32)
    agent.set_params(params)
    assert [agent.act(obs) for _ in range(20)] == [rebuilt.act(obs) for _ in range(20)]


def test_population_and_uncapped_round_trip(tmp_path):
    agent = make_agent("ann-abcd", 4, 2, True)
    params = agent.init_population(np.random.default_rng(1), 3)
    ck = load_checkpoint(save_checkpoint(tmp_path / "p.npz", agent.spec, params, "x", None))
    np.testing.assert_array_equal(ck.params, params)
    assert ck.horizon is None and ck.spec.neuron is None


def test_is_plain_npz_without_pickle(saved):
    _, _, path = saved
    with np.load(path, allow_pickle=False) as data:
        assert sorted(data.files) == ["metadata", "params"]
        meta = json.loads(str(data["metadata"]))
    assert meta["kind"] == "snn-stdp" and meta["neuron"] == "if" and meta["horizon"] == 400
    assert meta["settings"]["substeps"] == 3
    assert meta["format"] == "timegen-agent-checkpoint/2"
    assert meta["parameter_map"] == PARAMETER_MAP


def test_missing_file(tmp_path):
    with pytest.raises(CheckpointError, match=r"nope\.npz: no such checkpoint"):
        load_checkpoint(tmp_path / "nope.npz")


def test_truncated_file(saved):
    _, _, path = saved
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match=r"agent\.npz: not a readable \.npz"):
        load_checkpoint(path)


def test_corrupt_bytes(saved):
    _, _, path = saved
    data = bytearray(path.read_bytes())
    i = data.find(b"params.npy") + 200  # inside the params array
    data[i : i + 8] = b"\xff" * 8
    path.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match=r"agent\.npz: "):
        load_checkpoint(path)


def _rewrite(path, params=None, **changes):
    with np.load(path, allow_pickle=False) as data:
        p, meta = data["params"], json.loads(str(data["metadata"]))
    meta.update(changes)
    np.savez(path, params=p if params is None else params, metadata=np.array(json.dumps(meta)))


def test_wrong_parameter_count(saved):
    _, params, path = saved
    _rewrite(path, params=params[:-1])
    with pytest.raises(CheckpointError, match=r"agent\.npz: params are .* needs float64"):
        load_checkpoint(path)


def test_checksum_mismatch(saved):
    _, params, path = saved
    _rewrite(path, params=params + 1.0)
    with pytest.raises(CheckpointError, match="checksum"):
        load_checkpoint(path)


def test_bad_metadata(saved):
    _, _, path = saved
    _rewrite(path, kind="snn-magic")
    with pytest.raises(CheckpointError, match="unknown agent kind 'snn-magic'"):
        load_checkpoint(path)
    _rewrite(path, kind="snn-stdp", format="something-else/9")
    with pytest.raises(CheckpointError, match="format is 'something-else/9'"):
        load_checkpoint(path)


def test_pickled_content_is_refused(tmp_path):
    path = tmp_path / "evil.npz"
    np.savez(path, params=np.array([{"a": 1}], dtype=object), metadata=np.array("{}"))
    with pytest.raises(CheckpointError, match=r"evil\.npz"):
        load_checkpoint(path)


def test_not_a_zip(tmp_path):
    path = tmp_path / "text.npz"
    path.write_text("hello")
    with pytest.raises(CheckpointError, match=r"text\.npz: not a readable"):
        load_checkpoint(path)
    assert not zipfile.is_zipfile(path)


def test_expectations_must_match(saved):
    _, _, path = saved
    assert load_checkpoint(path, kind="snn-stdp", env_id="timegen/CartPole-v1", gen=7)
    with pytest.raises(CheckpointError, match="env_id is 'timegen/CartPole-v1', expected 'Ant'"):
        load_checkpoint(path, env_id="Ant")
    with pytest.raises(CheckpointError, match="horizon is 400, expected 200"):
        load_checkpoint(path, horizon=200)


def test_format_1_is_refused_as_predating_the_parameter_units(saved, tmp_path):
    _, params, path = saved
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["metadata"]))
    del meta["parameter_map"]  # a format-1 file has none
    meta["format"] = "timegen-agent-checkpoint/1"
    old = tmp_path / "old-v1.npz"
    np.savez(old, params=params, metadata=np.array(json.dumps(meta)))
    with pytest.raises(CheckpointError) as error:
        load_checkpoint(old)
    message = str(error.value)
    assert message.startswith(f"{old}: ")  # names the file
    for part in ("predates the parameter-units change", "no exact conversion",
                 "timegen train", "shipped"):  # fmt: skip
        assert part in message, part


@pytest.mark.parametrize("parameter_map", ["timegen-units/1", None])
def test_another_parameter_map_is_refused(saved, parameter_map):
    _, _, path = saved
    _rewrite(path, parameter_map=parameter_map)
    with pytest.raises(CheckpointError) as error:
        load_checkpoint(path)
    message = str(error.value)
    assert message.startswith(f"{path}: parameter map is {parameter_map!r}")
    assert PARAMETER_MAP in message and "timegen train" in message
