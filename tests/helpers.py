"""What several test files share: the repository's root, the problem the committed maps are of, and the command
line run in-process (exit code, stdout, stderr)."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "problems" / "paper_nominal.yaml"
"""The paper's disk with the nominal model and proportional feedback: the committed maps are of it."""


def run(capsys, argv: list[str]) -> tuple[int, str, str]:
    """``optcycle ARGV`` in this process: its exit code, stdout and stderr."""
    from optcycle.cli import main

    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err
