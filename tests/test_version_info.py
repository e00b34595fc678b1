"""The code version a report records: commit, describe and dirty state of a throw-away git checkout."""

import shutil
import subprocess

import pytest

from tmgym import __version__
from tmgym.version_info import code_version, version_line

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="needs git")


def _git(root, *args):
    subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=root, check=True,
                   capture_output=True)


def test_clean_dirty_and_reports_folder(tmp_path):
    (tmp_path / "reports").mkdir()
    (tmp_path / "code.py").write_text("x = 1\n")
    (tmp_path / "reports" / "report.md").write_text("old\n")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", "-A")
    _git(tmp_path, "commit", "-qm", "first")
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=tmp_path, capture_output=True, text=True).stdout.strip()
    clean = code_version(tmp_path)
    assert clean == {"tmgym": __version__, "git_commit": head, "git_describe": head[:7], "git_dirty": False,
                     "dirty_files": []}
    assert f"commit {head[:12]}" in version_line(clean) and "clean" in version_line(clean)
    (tmp_path / "reports" / "report.md").write_text("regenerated\n")  # a report being rewritten is not a change
    assert code_version(tmp_path)["git_dirty"] is False
    (tmp_path / "code.py").write_text("x = 2\n")
    (tmp_path / "new.py").write_text("y = 1\n")  # new and not ignored: the report could not be made again
    dirty = code_version(tmp_path)
    assert dirty["git_dirty"] is True and sorted(dirty["dirty_files"]) == ["code.py", "new.py"]
    assert dirty["git_describe"] == f"{head[:7]}-dirty"
    assert "with local changes to" in version_line(dirty) and "code.py" in version_line(dirty)


def test_not_a_checkout(tmp_path):
    v = code_version(tmp_path)  # tmp_path is outside any git checkout
    assert v["git_commit"] is None and v["git_dirty"] is None and v["tmgym"] == __version__
    assert "not a git checkout" in version_line(v)


def test_same_code_ignores_commits_that_only_change_reports(tmp_path):
    from tmgym.version_info import same_code

    (tmp_path / "reports").mkdir()
    (tmp_path / "code.py").write_text("x = 1\n")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", "-A")
    _git(tmp_path, "commit", "-qm", "code")

    def head():
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=tmp_path, capture_output=True, text=True).stdout.strip()

    first = head()
    (tmp_path / "reports" / "report.md").write_text("a report\n")
    _git(tmp_path, "add", "-A")
    _git(tmp_path, "commit", "-qm", "a report")
    reports_only = head()
    (tmp_path / "code.py").write_text("x = 2\n")
    _git(tmp_path, "commit", "-qam", "code change")
    changed = head()
    assert same_code(first, first, tmp_path) is True
    assert same_code(first, reports_only, tmp_path) is True
    assert same_code(first, changed, tmp_path) is False
    assert same_code(None, first, tmp_path) is None and same_code("0" * 40, first, tmp_path) is None
