"""Which code a report was made from, and on what machine: written into every generated report.

A report states the tmgym version and, in a git checkout, the commit, ``git describe`` and whether the
code differed from that commit (a changed or a new, not ignored, file). Changes under ``reports/`` (the
reports themselves, rewritten one after another by ``make reports``) do not count: a report would
otherwise call its own regeneration dirty. Outside a git checkout (an installed wheel) only the package
version is known.
"""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path
from typing import Any

from . import __version__
from .paths import PROJECT_ROOT, REPORTS_DIR

_GIT_TIMEOUT_S = 10.0


def _git(args: list[str], root: Path) -> str:
    """stdout of ``git <args>`` in ``root`` (raises OSError / SubprocessError when git or the checkout is missing)."""
    return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=_GIT_TIMEOUT_S,
                          check=True).stdout.rstrip("\n")  # status lines start with a meaningful space


def code_version(root: Path = PROJECT_ROOT) -> dict[str, Any]:
    """``{"tmgym", "git_commit", "git_describe", "git_dirty", "dirty_files"}`` of the checkout at ``root``.

    ``git_dirty`` is True when a file outside ``reports/`` differs from the commit or is new and not ignored
    (``dirty_files`` lists up to ten of them); every git field is None when ``root`` is not a git checkout.
    """
    out: dict[str, Any] = {"tmgym": __version__, "git_commit": None, "git_describe": None, "git_dirty": None,
                           "dirty_files": []}
    try:
        out["git_commit"] = _git(["rev-parse", "HEAD"], root)
        describe = _git(["describe", "--always"], root)
        reports = REPORTS_DIR.relative_to(PROJECT_ROOT).as_posix()  # the same folder of any checkout
        changed = _git(["status", "--porcelain", "--untracked-files=normal", "--", ".", f":(exclude){reports}"], root)
    except (OSError, subprocess.SubprocessError):
        return out
    files = [line[3:] for line in changed.splitlines() if line.strip()]
    out["git_dirty"] = bool(files)
    out["git_describe"] = describe + ("-dirty" if files else "")  # git's own --dirty would count reports/ too
    out["dirty_files"] = files[:10]
    return out


def same_code(commit_a: str | None, commit_b: str | None, root: Path = PROJECT_ROOT) -> bool | None:
    """Whether two commits hold the same code: no difference outside ``reports/`` (True), some (False), or unknown
    (None: a commit missing, or no git). A report regenerated in a later commit that only added reports is made
    from the same code as its dataset."""
    if not commit_a or not commit_b:
        return None
    if commit_a == commit_b:
        return True
    reports = REPORTS_DIR.relative_to(PROJECT_ROOT).as_posix()
    try:
        diff = subprocess.run(["git", "diff", "--quiet", commit_a, commit_b, "--", ".", f":(exclude){reports}"],
                              cwd=root, capture_output=True, timeout=_GIT_TIMEOUT_S)
    except (OSError, subprocess.SubprocessError):
        return None
    return {0: True, 1: False}.get(diff.returncode)


def version_line(version: dict[str, Any] | None = None) -> str:
    """One Markdown line for a report's header, e.g. ``Code: tmgym 0.1.0, commit 24e8ce7 (clean).``"""
    v = code_version() if version is None else version
    package = f"tmgym {v.get('tmgym', '(version unknown)')}"
    if v.get("git_commit") is None:
        return f"Code: {package} (not a git checkout: the commit is not known)."
    describe = f"`git describe`: {v['git_describe']}; " if v.get("git_describe") else ""
    files = v.get("dirty_files") or []
    state = ("clean" if v.get("git_dirty") is False else "dirty state not recorded" if v.get("git_dirty") is None
             else f"with local changes to {', '.join(files)}" if files else "with local changes")
    return f"Code: {package}, commit {v['git_commit'][:12]} ({describe}{state})."


def machine_description() -> str:
    """The machine a timing was measured on: CPU count, memory and whether a CUDA GPU was visible."""
    cores = os.cpu_count() or 0
    try:
        memory_gib = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
        memory = f"{memory_gib:.0f} GiB"
    except (ValueError, OSError, AttributeError):
        memory = "memory unknown"
    try:
        import torch

        gpu = f"GPU {torch.cuda.get_device_name(0)}" if torch.cuda.is_available() else "no GPU"
    except ImportError:
        gpu = "GPU unknown"
    return f"{platform.machine()}, {cores} CPU cores, {memory}, {gpu}, Python {platform.python_version()}"
