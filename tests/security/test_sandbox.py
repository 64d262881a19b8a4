"""The agent's process is a sandbox: environment, working folder, limits, no survivors, and
no writes outside its scratch folder where the platform allows it (:mod:`timegen.sandbox`)."""

import fcntl
import os
import time
from pathlib import Path

import pytest

import timegen
from tests.security.hostile import CARTPOLE, OBS, agent_folder, submission_file
from timegen.isolation import AgentCrashed, AgentProcess, build
from timegen.protocol import TaskProtocol
from timegen.sandbox import DEFAULT_LIMITS, Limits, agent_environment
from timegen.scoring import score_submission
from timegen.submission import load_submission

TINY = TaskProtocol(CARTPOLE, (100,), episodes=1, max_lifetime=50, seed=0)


def _act(tmp_path, code, kwargs=None, **options):
    """What the hostile agent's first ``act`` returns, and its process's sandbox report."""
    with AgentProcess([agent_folder(tmp_path, code)], **options) as process:
        agent = build(process, "hostile:make", kwargs or {}, name="hostile")
        agent.reset(0)
        return agent.act(OBS), process.sandbox


def test_the_scorers_secret_variables_do_not_reach_the_agent(tmp_path, monkeypatch):
    monkeypatch.setenv("SCORER_API_TOKEN", "s3cret-value")
    code = """
    import os

    class Snoop(Agent):
        def act(self, obs):
            return int(any("s3cret-value" in v for v in os.environ.values()))

    def make(**kwargs):
        return Snoop()
    """
    seen, _ = _act(tmp_path, code)
    assert seen == 0


def test_the_environment_is_an_allow_list_with_home_in_scratch():
    scorer = {"PATH": "/usr/bin", "LC_ALL": "C.UTF-8", "AWS_SECRET_ACCESS_KEY": "k",
              "GITHUB_TOKEN": "t", "PYTHONPATH": "/elsewhere", "HOME": "/root"}  # fmt: skip
    assert agent_environment("/scratch", scorer) == {
        "PATH": "/usr/bin", "LC_ALL": "C.UTF-8",
        "HOME": "/scratch", "TMPDIR": "/scratch", "TMP": "/scratch", "TEMP": "/scratch",
    }  # fmt: skip


def test_the_agent_cannot_see_the_scorers_processes_in_its_pid_namespace(tmp_path):
    code = """
    import os

    class Snoop(Agent):
        def __init__(self, pid):
            self.pid = pid

        def act(self, obs):
            return int(os.path.exists(f"/proc/{self.pid}/environ"))

    def make(scorer, **kwargs):
        return Snoop(scorer)
    """
    seen, sandbox = _act(tmp_path, code, {"scorer": os.getpid()})
    if not sandbox["read_only"]:
        pytest.skip(f"no PID and mount namespace here ({sandbox['refused']})")
    assert seen == 0


def test_the_agent_works_in_a_fresh_scratch_folder_removed_after_it(tmp_path):
    folder = agent_folder(tmp_path, """
    import os

    class Where(Agent):
        def act(self, obs):
            empty = not os.listdir(".")
            open("mine.txt", "w").write("scratch is writable")
            return int(empty) + 2 * int(os.environ["HOME"] == os.getcwd())

    def make(**kwargs):
        return Where()
    """)  # fmt: skip
    with AgentProcess([folder]) as process:
        agent = build(process, "hostile:make", {}, name="hostile")
        agent.reset(0)
        assert agent.act(OBS) == 3
        scratch = Path(process.scratch)
        assert scratch != Path.cwd() and (scratch / "mine.txt").is_file()
    assert not scratch.exists()


def test_the_default_resource_limits_hold_in_the_agents_process(tmp_path):
    code = """
    import resource

    class Limits(Agent):
        def act(self, obs):
            return [resource.getrlimit(getattr(resource, name))[1]
                    for name in ("RLIMIT_AS", "RLIMIT_CPU", "RLIMIT_FSIZE")]

    def make(**kwargs):
        return Limits()
    """
    limits, _ = _act(tmp_path, code)
    expected = [DEFAULT_LIMITS.address_space, DEFAULT_LIMITS.cpu_seconds, DEFAULT_LIMITS.file_size]
    assert list(limits) == expected


def test_memory_beyond_the_address_space_limit_is_refused(tmp_path):
    code = """
    class Greedy(Agent):
        def act(self, obs):
            self.hoard = bytearray(3 << 30)
            return 0

    def make(**kwargs):
        return Greedy()
    """
    with pytest.raises(AgentCrashed, match="MemoryError"):
        _act(tmp_path, code, limits=Limits(address_space=2 << 30))


def test_a_file_beyond_the_size_limit_is_not_written(tmp_path):
    code = """
    class Writer(Agent):
        def act(self, obs):
            with open("big.bin", "wb") as f:
                f.write(b"x" * 10_000)
            return 0

    def make(**kwargs):
        return Writer()
    """
    with pytest.raises(AgentCrashed, match="File too large"):
        _act(tmp_path, code, limits=Limits(file_size=4096))


def test_cpu_time_beyond_the_limit_ends_the_agent(tmp_path):
    code = """
    class Spinner(Agent):
        def act(self, obs):
            while True:
                pass

    def make(**kwargs):
        return Spinner()
    """
    with pytest.raises(AgentCrashed, match="died"):
        _act(tmp_path, code, limits=Limits(cpu_seconds=1))


def test_processes_beyond_the_limit_are_refused(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root is exempt from RLIMIT_NPROC")
    code = """
    import os, time

    class Forker(Agent):
        def act(self, obs):
            children = []
            try:
                for _ in range(50):
                    pid = os.fork()
                    if pid == 0:
                        time.sleep(5)
                        os._exit(0)
                    children.append(pid)
            except BlockingIOError:
                return len(children)
            return -1

    def make(**kwargs):
        return Forker()
    """
    started, _ = _act(tmp_path, code, limits=Limits(processes=5))
    assert 0 <= started <= 5


DETACH = """
import fcntl, os, time

def make(lock, **kwargs):
    if os.fork() == 0:  # a double fork and a new session: out of every process group
        os.setsid()
        if os.fork() == 0:
            fd = os.open(lock, os.O_RDONLY)
            fcntl.flock(fd, fcntl.LOCK_EX)
            time.sleep(60)
        os._exit(0)
    os.wait()
    return Agent()
"""
"""A factory that leaves a detached grandchild holding a lock on the file ``lock``."""


def _held(lock: Path) -> bool:
    fd = os.open(lock, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


def _wait_for(condition, seconds: float = 15.0) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.02)
    return False


@pytest.mark.parametrize("namespaces", [True, False], ids=["pid-namespace", "subreaper"])
def test_a_detached_grandchild_is_ended_with_the_agents_process(tmp_path, namespaces):
    lock = tmp_path / "lock"
    lock.touch()
    process = AgentProcess([agent_folder(tmp_path, DETACH)], namespaces=namespaces)
    build(process, "hostile:make", {"lock": str(lock)}, name="hostile")
    assert _wait_for(lambda: _held(lock)), "the grandchild never started"
    assert process.sandbox["reaper"] == ("pid-namespace" if namespaces else "subreaper") or (
        namespaces and process.sandbox["reaper"] == "subreaper"  # a platform without them
    )
    process.close()
    assert _wait_for(lambda: not _held(lock), 5.0), "the detached grandchild survived"


def test_a_detached_grandchild_is_gone_once_scoring_ends(tmp_path):
    lock = tmp_path / "lock"
    lock.touch()
    agent_folder(tmp_path, DETACH)
    path = submission_file(tmp_path, "hostile:make", f'kwargs = {{ lock = "{lock}" }}')
    result = score_submission(load_submission(path), protocol=TINY, out=tmp_path / "out")
    assert result.error is None and len(result.table) == 1
    assert not _held(lock), "a process the agent started outlived its scoring"


def test_the_agent_cannot_write_timegens_installed_files(tmp_path):
    code = """
    class Vandal(Agent):
        def __init__(self, target):
            self.target = target

        def act(self, obs):
            try:
                open(self.target, "a").close()  # appends nothing: harmless if it succeeds
            except OSError:
                return 0
            return 1

    def make(target, **kwargs):
        return Vandal(target)
    """
    target = Path(timegen.__file__)
    before = target.read_bytes()
    wrote, sandbox = _act(tmp_path, code, {"target": str(target)})
    if not sandbox["read_only"]:
        pytest.skip(f"no mount namespace here, nothing is read-only ({sandbox['refused']})")
    assert wrote == 0 and target.read_bytes() == before
