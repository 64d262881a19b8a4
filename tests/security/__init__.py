"""Hostile submissions (issue 26), written as a third party would write them.

Here: forged results (``test_forging``), the portable board (``test_portable_board``), the
agent process's sandbox (``test_sandbox``) and bad inputs (``test_bad_inputs``). The cases
fixed earlier are tested beside the code they concern: NaN and 1e300 parameters become a
diverged lifetime (``tests/baselines/test_evaluate_cli.py``), ``--step-timeout`` must be a
finite positive number (``tests/commands/test_options.py``), requirements are names and
version specifiers only and symlinks may not leave the submission's tree
(``tests/test_submission.py``), a symlink in ``results/`` is removed, not followed
(``tests/test_leaderboard.py``), and a streamed agent cannot report its own lifespan
(``tests/test_replay.py``).
"""
