"""Checks of the output paths given on the command line, before anything runs or is written.

An output folder (``--out DIR`` of run, plant, ecu, monitor, soak, replay, sweep, certs) may
exist as a folder or not exist yet; an output file (``estimate-speed --out OUT.csv``) may exist
as a file or not yet (``keygen --out`` checks its own: it never overwrites).
Anything else — the path names an existing file where a folder is wanted, a folder where a file
is wanted, or a part of the path is a file — is invalid input (exit code 2), reported before
the command starts.
"""

from __future__ import annotations

from pathlib import Path

from hil_bench.errors import InputError


def _parent_problem(path: Path) -> str | None:
    """What is wrong with the folders above ``path`` (an existing file among them), if anything."""
    for parent in path.absolute().parents:
        if parent.exists():
            return None if parent.is_dir() else f"{parent} is a file, not a folder"
    return None


def check_output_folder(
    path: Path | None, option: str = "--out", what: str = "a folder for the run"
) -> None:
    """``path`` can be an output folder: an existing folder, or a path where one can be made."""
    if path is None:
        return
    expected = f"{what} (existing or new)"
    if path.exists() and not path.is_dir():
        raise InputError(option, "", expected, f"{path}: a file")
    problem = _parent_problem(path)
    if problem is not None:
        raise InputError(option, "", expected, problem)


def check_output_file(path: Path, option: str = "--out") -> None:
    """``path`` can be written as a file: an existing file or a new one in a possible folder."""
    if path.is_dir():
        raise InputError(option, "", "an output file (existing or new)", f"{path}: a folder")
    problem = _parent_problem(path)
    if problem is not None:
        raise InputError(option, "", "an output file (existing or new)", problem)
