"""Submission files: validation with line-precise errors, bounds, the folder tree every path
must stay in, and the completeness rule (only complete submissions are ranked)."""

import os
import shutil
from pathlib import Path

import pytest

from timegen import confine, submission
from timegen.protocol import MIN_RUNS_PER_HORIZON, PERTURBATION_VERSION, VERSION, TaskProtocol
from timegen.submission import SubmissionError, is_complete, load_submission, missing_runs

SCRIPTED = Path(__file__).parent / "scripted"
SHIPPED = Path(__file__).parents[1] / "baselines" / "checkpoints"
CARTPOLE_HORIZONS = (100, 200, 400, 800, 1600, 3000)

GOOD = """\
name = "linear"
authors = ["tests"]
env_id = "timegen/CartPole-v1"

[agent]
entry_point = "scripted_agents:balancer"
path = "agents"

[checkpoints]
"100" = []
"400" = []
"""


def write(tmp_path, text, name="sub.toml"):
    """``tmp_path/name`` with ``text``, beside a copy of the scripted agents in ``agents/``."""
    if not (tmp_path / "agents").exists():
        shutil.copytree(SCRIPTED, tmp_path / "agents", ignore=shutil.ignore_patterns("__py*"))
    path = tmp_path / name
    path.write_text(text)
    return path


def problems(tmp_path, text, **kw):
    with pytest.raises(SubmissionError) as info:
        load_submission(write(tmp_path, text), **kw)
    return info.value.problems


def checkpoints(**horizons: str) -> str:
    """GOOD with its checkpoints table replaced by ``"H" = VALUE`` lines."""
    head = GOOD.split("[checkpoints]")[0]
    return head + "[checkpoints]\n" + "".join(f'"{h[1:]}" = {v}\n' for h, v in horizons.items())


def test_a_good_submission_loads(tmp_path):
    sub = load_submission(write(tmp_path, GOOD))
    assert sub.name == "linear" and sub.horizons == (100, 400)
    assert not sub.is_reference
    assert sub.files == (tmp_path / "sub.toml",)
    assert sub.root == tmp_path and sub.protocol == VERSION
    assert sub.code_files() == [tmp_path / "agents" / "scripted_agents.py"]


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
        f"{tmp_path / 'sub.toml'}:11: horizon 450 is not in protocol v3 for timegen/CartPole-v1 "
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


# ------------------------------------------------------------------ protocol version


def test_the_completeness_rule_is_protocol_v2():
    assert (VERSION, PERTURBATION_VERSION, MIN_RUNS_PER_HORIZON) == ("v3", "perturb-v3", 1)


def test_a_submission_declaring_an_older_protocol_is_refused(tmp_path):
    found = problems(tmp_path, GOOD.replace('env_id = "', 'protocol = "v1"\nenv_id = "'))
    assert found == [
        f"{tmp_path / 'sub.toml'}:3: protocol must be 'v3' (the current one), got 'v1'"
    ]


def test_a_suite_submission_may_declare_the_suite_protocol(tmp_path):
    text = GOOD.replace("CartPole-v1", "CartPole-HeavyPole-v1").replace(
        'env_id = "', 'protocol = "perturb-v3"\nenv_id = "'
    )
    assert load_submission(write(tmp_path, text)).protocol == "perturb-v3"
    found = problems(tmp_path, text.replace('"perturb-v3"', '"v3"'))
    assert found[0].endswith("protocol must be 'perturb-v3' (the current one), got 'v3'")


# ------------------------------------------------------------------ completeness


def test_missing_runs_names_every_horizon_a_subset_leaves_out(tmp_path):
    sub = load_submission(write(tmp_path, GOOD))  # H = 100 and 400 of CartPole's six
    assert missing_runs(sub) == [
        "H = 200: no runs", "H = 800: no runs", "H = 1600: no runs", "H = 3000: no runs",
    ]  # fmt: skip
    assert not is_complete(sub)
    two = TaskProtocol("timegen/CartPole-v1", (100, 400), episodes=2, max_lifetime=50)
    assert missing_runs(sub, two) == [] and is_complete(sub, two)


def test_a_submission_with_every_horizon_is_complete(tmp_path):
    full = checkpoints(**{f"h{h}": "[]" for h in CARTPOLE_HORIZONS})
    sub = load_submission(write(tmp_path, full))
    assert sub.runs(100) == 1 and sub.runs(250) == 0  # an empty list is one run
    assert missing_runs(sub) == [] and is_complete(sub)


def test_too_few_runs_at_a_horizon_say_how_many(tmp_path, monkeypatch):
    (tmp_path / "a.npz").write_bytes(b"x")
    (tmp_path / "b.npz").write_bytes(b"x")
    text = checkpoints(h100='["a.npz", "b.npz"]', h200='["a.npz"]')
    sub = load_submission(write(tmp_path, text))
    two = TaskProtocol("timegen/CartPole-v1", (100, 200, 400), episodes=1, max_lifetime=50)
    monkeypatch.setattr(submission, "MIN_RUNS_PER_HORIZON", 2)
    assert missing_runs(sub, two) == ["H = 200: 1 of 2 runs", "H = 400: no runs"]


# ------------------------------------------------------------------ bounds


def test_a_file_over_the_size_limit_is_refused_before_it_is_parsed(tmp_path):
    path = write(tmp_path, GOOD + "#" * submission.MAX_FILE_BYTES + "\n")
    with pytest.raises(SubmissionError) as info:
        load_submission(path)
    (only,) = info.value.problems
    assert only.startswith(f"{path}: {path.stat().st_size:,} bytes; a submission file has at most")


def test_a_file_that_is_not_text_is_a_problem_not_a_traceback(tmp_path):
    path = tmp_path / "binary.toml"
    path.write_bytes(b"name = \xff\xfe\n")
    with pytest.raises(SubmissionError, match="not UTF-8 text"):
        load_submission(path)


def test_too_many_runs_at_one_horizon_points_at_its_line(tmp_path):
    many = "[" + ", ".join(f'"c{i}.npz"' for i in range(11)) + "]"
    found = problems(tmp_path, GOOD.replace('"400" = []', f'"400" = {many}'))
    assert found == [f"{tmp_path / 'sub.toml'}:11: 11 runs at horizon 400; at most 10"]


def test_too_many_lifetimes_in_all_point_at_the_checkpoints_table(tmp_path):
    for i in range(7):
        (tmp_path / f"c{i}.npz").write_bytes(b"x")
    seven = "[" + ", ".join(f'"c{i}.npz"' for i in range(7)) + "]"
    found = problems(tmp_path, checkpoints(**{f"h{h}": seven for h in CARTPOLE_HORIZONS}))
    assert found == [
        f"{tmp_path / 'sub.toml'}:9: 42 runs × 5 episodes = 210 lifetimes to score under "
        "protocol v3; at most 200"
    ]


def test_requirements_are_bounded_and_cannot_pass_pip_options(tmp_path):
    many = "[" + ", ".join(f'"pkg{i}"' for i in range(21)) + "]"
    found = problems(tmp_path, GOOD.replace("[checkpoints]", f"requirements = {many}\n\n[c"
                                            "heckpoints]"))  # fmt: skip
    assert found == [f"{tmp_path / 'sub.toml'}:9: 21 requirements; at most 20"]
    bad = '["numpy>=1.26", "--extra-index-url http://example.com"]'
    found = problems(
        tmp_path, GOOD.replace("[checkpoints]", f"requirements = {bad}\n[checkpoints]")
    )
    assert len(found) == 1 and found[0].startswith(
        f"{tmp_path / 'sub.toml'}:9: '--extra-index-url http://example.com' is not a plain "
        "requirement (pip option, URL or malformed): give a package name"
    )


@pytest.mark.parametrize(("requirement", "why"), [
    ("git+https://example.com/pkg.git", "pip option, URL or malformed"),
    ("pkg @ https://example.com/pkg-1.0.tar.gz", "a direct reference"),
    ("pkg[extra]>=1", "extras and markers are not allowed"),
    ("pkg; python_version > '3'", "extras and markers are not allowed"),
    ("-r other.txt", "pip option, URL or malformed"),
])  # fmt: skip
def test_requirements_are_names_and_version_specifiers_only(tmp_path, requirement, why):
    text = GOOD.replace("[checkpoints]", f'requirements = ["numpy>=1.26", "{requirement}"]\n'
                                         "[checkpoints]")  # fmt: skip
    (found,) = problems(tmp_path, text)
    assert f"{requirement!r} is not a plain requirement ({why})" in found


def test_a_flood_of_problems_is_cut_after_fifty(tmp_path):
    horizons = "".join(f'"x{h}" = []\n' for h in range(60))  # none is a horizon
    found = problems(tmp_path, GOOD.split("[checkpoints]")[0] + "[checkpoints]\n" + horizons)
    assert len(found) == 51 and found[-1] == f"{tmp_path / 'sub.toml'}: ... and 10 more"


# ------------------------------------------------------------------ the folder tree


@pytest.mark.parametrize(
    ("checkpoint", "why"),
    [
        ("../../../../../../../../etc/passwd", "leads outside the submission's folder tree"),
        ("/etc/hostname", "absolute path '/etc/hostname'"),
    ],
)
def test_a_checkpoint_outside_the_folder_is_refused_at_its_line(tmp_path, checkpoint, why):
    found = problems(tmp_path, GOOD.replace('"100" = []', f'"100" = ["{checkpoint}"]'))
    assert len(found) == 1 and found[0].startswith(f"{tmp_path / 'sub.toml'}:10: ")
    assert why in found[0]


def test_a_symlinked_checkpoint_that_points_outside_is_refused(tmp_path):
    outside = tmp_path / "elsewhere.npz"
    outside.write_bytes(b"x")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "ckpt.npz").symlink_to(outside)
    path = write(tmp_path / "sub", GOOD.replace('"100" = []', '"100" = ["ckpt.npz"]'))
    with pytest.raises(SubmissionError) as info:
        load_submission(path)
    (only,) = info.value.problems
    assert only.startswith(f"{path}:10: path 'ckpt.npz' leads outside the submission's folder")
    assert str(outside) in only


def test_path_slash_is_refused_without_walking_the_filesystem(tmp_path, monkeypatch):
    write(tmp_path, GOOD)  # copies the agents folder before os.scandir is watched
    walked, scandir = [], os.scandir
    monkeypatch.setattr(confine.os, "scandir", lambda p: walked.append(p) or scandir(p))
    found = problems(tmp_path, GOOD.replace('path = "agents"', 'path = "/"'))
    assert found == [
        f"{tmp_path / 'sub.toml'}:7: absolute path '/': give it relative to the submission file"
    ]
    found = problems(tmp_path, GOOD.replace('path = "agents"', 'path = "../../../../../.."'))
    assert len(found) == 1 and ":7: path '../../../../../..' leads outside" in found[0]
    assert walked == []


def test_a_symlinked_agent_folder_or_file_that_points_outside_is_refused(tmp_path):
    outside = tmp_path / "outside"
    shutil.copytree(SCRIPTED, outside, ignore=shutil.ignore_patterns("__py*"))
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "linked").symlink_to(outside)
    text = GOOD.replace('path = "agents"', 'path = "linked"')
    found = problems(sub, text)
    assert len(found) == 1 and found[0].startswith(f"{sub / 'sub.toml'}:7: path 'linked' leads")
    (sub / "agents" / "helper.py").symlink_to(outside / "scripted_agents.py")
    found = problems(sub, GOOD)
    assert len(found) == 1 and f"{sub / 'agents' / 'helper.py'} resolves to" in found[0]


def test_an_agent_folder_too_big_to_walk_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(confine, "MAX_CODE_ENTRIES", 3)
    write(tmp_path, GOOD)
    for i in range(3):
        (tmp_path / "agents" / f"extra{i}.txt").write_text("")
    found = problems(tmp_path, GOOD)
    assert len(found) == 1 and "more than 3 files and folders to walk" in found[0]


def test_code_files_refuses_a_folder_changed_to_point_outside_after_validation(tmp_path):
    sub = load_submission(write(tmp_path, GOOD))
    (tmp_path / "agents" / "sneaky.py").symlink_to("/etc/hostname")
    with pytest.raises(SubmissionError, match=r"sneaky\.py resolves to /etc/hostname"):
        sub.dependencies()  # what the caches hash


def test_a_board_submission_lives_in_the_board(tmp_path):
    """A file in ``ROOT/submissions/`` may use ``ROOT/agents``; nothing above ROOT."""
    board = tmp_path / "board"
    (board / "submissions").mkdir(parents=True)
    shutil.copytree(SCRIPTED, board / "agents", ignore=shutil.ignore_patterns("__py*"))
    (tmp_path / "secret.npz").write_bytes(b"x")
    text = GOOD.replace('path = "agents"', 'path = "../agents"')
    path = board / "submissions" / "sub.toml"
    path.write_text(text)
    assert load_submission(path).root == board
    path.write_text(text.replace('"100" = []', '"100" = ["../../secret.npz"]'))
    with pytest.raises(SubmissionError, match=r"sub.toml:10: path '../../secret.npz' leads"):
        load_submission(path)
    path.write_text(text)
    with pytest.raises(SubmissionError, match="outside the submission's folder tree"):
        load_submission(path, root=board / "agents")  # an explicit root: the file is outside


def test_a_reference_agent_may_list_the_checkpoints_timegen_ships(tmp_path):
    shipped = SHIPPED / "ann-oja-ff-h100-s0.npz"
    relative = os.path.relpath(shipped, tmp_path)
    text = f"""\
name = "shipped"
authors = ["tests"]
env_id = "timegen/CartPole-v1"

[agent]
kind = "ann-oja"

[checkpoints]
"100" = ["{relative}"]
"""
    sub = load_submission(write(tmp_path, text))
    assert sub.checkpoints[100] == (shipped.resolve(),)
    found = problems(tmp_path, text.replace(relative, str(shipped)))  # absolute: refused
    assert found == [
        f"{tmp_path / 'sub.toml'}:9: absolute path {str(shipped)!r}: give it relative to the "
        "submission file"
    ]
    third_party = GOOD.replace('"100" = []', f'"100" = ["{relative}"]')  # not a kind's file
    found = problems(tmp_path, third_party)
    assert len(found) == 1 and f":10: path {relative!r} leads outside" in found[0]
