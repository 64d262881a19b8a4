"""Submission files: validation with line-precise errors."""

from pathlib import Path

import pytest

from timegen.submission import SubmissionError, load_submission

SCRIPTED = Path(__file__).parent / "scripted"

GOOD = f"""\
name = "linear"
authors = ["tests"]
env_id = "timegen/CartPole-v1"

[agent]
entry_point = "scripted_agents:balancer"
path = "{SCRIPTED}"

[checkpoints]
"100" = []
"400" = []
"""


def write(tmp_path, text, name="sub.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def problems(tmp_path, text):
    with pytest.raises(SubmissionError) as info:
        load_submission(write(tmp_path, text))
    return info.value.problems


def test_a_good_submission_loads(tmp_path):
    sub = load_submission(write(tmp_path, GOOD))
    assert sub.name == "linear" and sub.horizons == (100, 400)
    assert not sub.is_reference
    assert sub.files == (tmp_path / "sub.toml",)


def test_missing_field_is_reported(tmp_path):
    found = problems(tmp_path, GOOD.replace('authors = ["tests"]\n', ""))
    assert found == [f"{tmp_path / 'sub.toml'}:1: missing required field 'authors'"]


def test_unknown_env_id_points_at_its_line(tmp_path):
    found = problems(tmp_path, GOOD.replace("CartPole-v1", "CartPol-v1"))
    assert len(found) == 1
    assert found[0].startswith(f"{tmp_path / 'sub.toml'}:3: unknown env id 'timegen/CartPol-v1'")


def test_horizon_outside_the_protocol_points_at_its_line(tmp_path):
    found = problems(tmp_path, GOOD.replace('"400" = []', '"450" = []'))
    assert found == [
        f"{tmp_path / 'sub.toml'}:11: horizon 450 is not in protocol v1 for timegen/CartPole-v1 "
        "(horizons: 100, 200, 400, 800, 1600, 3000)"
    ]


def test_missing_checkpoint_points_at_its_line(tmp_path):
    found = problems(tmp_path, GOOD.replace('"100" = []', '"100" = ["nope.npz"]'))
    assert found == [f"{tmp_path / 'sub.toml'}:10: checkpoint not found: 'nope.npz'"]


def test_reference_agents_need_a_known_kind_and_checkpoints(tmp_path):
    text = GOOD.replace('entry_point = "scripted_agents:balancer"', 'kind = "ann-ojaa"')
    found = problems(tmp_path, text)
    assert any(":6: unknown kind 'ann-ojaa'" in p for p in found)
    assert any(":10: a reference agent needs at least one checkpoint file" in p for p in found)


def test_every_problem_is_listed_at_once(tmp_path):
    text = GOOD.replace('name = "linear"', 'name = "bad name!"').replace(
        'path = "', 'colour = "blue"\npath = "'
    )
    found = problems(tmp_path, text)
    assert any(":1: name must be" in p for p in found)
    assert any(":7: unknown field 'colour'" in p for p in found)


def test_bad_toml_and_missing_file(tmp_path):
    assert "not valid TOML" in problems(tmp_path, "name = \n")[0]
    with pytest.raises(SubmissionError, match="file not found"):
        load_submission(tmp_path / "absent.toml")


def test_entry_point_and_kind_are_exclusive(tmp_path):
    text = GOOD.replace("[agent]\n", '[agent]\nkind = "ann-oja"\n')
    assert any("exactly one of kind" in p for p in problems(tmp_path, text))
