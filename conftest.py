"""pytest's configuration for this checkout: without pytest-xdist (the ``dev`` extra has it),
the ``-n`` of pyproject's addopts is accepted and ignored, and the tests run in one process."""

import importlib.util


def pytest_addoption(parser):
    if importlib.util.find_spec("xdist") is None:
        help_text = "worker processes: pytest-xdist is not installed, so ignored"
        # ``_addoption``, as pytest-xdist registers -n: pytest reserves lowercase short options
        parser.getgroup("xdist")._addoption("-n", "--numprocesses", default=None, help=help_text)
