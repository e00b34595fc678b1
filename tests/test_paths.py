"""tmgym.paths: one lookup for configs and input files, by name or by path, with messages that say where it looked."""

from __future__ import annotations

import pytest

from tmgym import paths
from tmgym.paths import ConfigNotFoundError, find_config, find_file, known_configs


def test_a_name_is_the_yaml_of_that_name_in_its_kind_folder():
    for kind in paths.CONFIG_KINDS:
        names = known_configs(kind)
        assert names, f"configs/{kind} ships no config"
        assert find_config(kind, names[0]) == (paths.CONFIG_DIR / kind / f"{names[0]}.yaml").resolve()
    assert find_config("envs", "nominal").read_text() == (paths.PROJECT_ROOT / "configs/envs/nominal.yaml").read_text()


def test_known_configs_lists_exactly_the_yaml_stems_of_the_folder():
    expected = sorted(p.stem for p in (paths.PROJECT_ROOT / "configs" / "train").iterdir() if p.suffix == ".yaml")
    assert known_configs("train") == expected and "ppo_short" in expected


def test_a_relative_path_is_tried_from_the_base_dir_then_the_working_directory_then_the_project_root(
        tmp_path, monkeypatch):
    base, cwd = tmp_path / "base", tmp_path / "cwd"
    for folder in (base, cwd):
        (folder / "configs" / "envs").mkdir(parents=True)
        (folder / "configs" / "envs" / "nominal.yaml").write_text(f"# {folder.name}\n")
    monkeypatch.chdir(cwd)
    rel = "configs/envs/nominal.yaml"
    assert find_config("envs", rel, base_dir=base) == (base / rel).resolve()
    assert find_config("envs", rel) == (cwd / rel).resolve()
    (cwd / rel).unlink()
    assert find_config("envs", rel) == (paths.PROJECT_ROOT / rel).resolve()
    absolute = base / rel
    assert find_config("envs", absolute) == absolute.resolve()


def test_a_missing_name_says_what_was_asked_where_it_looked_and_the_known_names():
    with pytest.raises(ConfigNotFoundError) as info:
        find_config("train", "ppo_shrot")
    msg = str(info.value)
    assert "no training config named 'ppo_shrot'" in msg
    assert str(paths.CONFIG_DIR / "train" / "ppo_shrot.yaml") in msg
    assert str(known_configs("train")) in msg
    assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, ValueError)


def test_a_missing_path_names_every_place_looked_at(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FileNotFoundError) as info:
        find_config("campaigns", "nowhere/spec.yaml", base_dir=tmp_path / "b")
    msg = str(info.value)
    for place in (tmp_path / "b" / "nowhere/spec.yaml", tmp_path / "nowhere/spec.yaml",
                  paths.PROJECT_ROOT / "nowhere/spec.yaml"):
        assert str(place) in msg
    assert "campaign spec file 'nowhere/spec.yaml' not found" in msg and "nominal_small" in msg


def test_an_unknown_kind_is_refused_with_the_allowed_kinds():
    with pytest.raises(ValueError, match=r"config kind must be one of \['benchmark', 'bodies'.*got 'env'"):
        find_config("env", "nominal")


def test_the_shapes_folder_follows_the_environment_variable(tmp_path, monkeypatch):
    monkeypatch.delenv(paths.SHAPES_DIR_ENV, raising=False)
    assert paths.shapes_dir() == paths.PROJECT_ROOT.parent / "shared" / "shapes"
    monkeypatch.setenv(paths.SHAPES_DIR_ENV, str(tmp_path))
    assert paths.shapes_dir() == tmp_path
    (tmp_path / "cube.obj").write_text("v 0 0 0\n")
    # a relative path not found elsewhere is looked up by its file name in the extra folders (the shapes folder)
    monkeypatch.chdir(tmp_path.parent)
    assert find_file("no/such/dir/cube.obj", also=[paths.shapes_dir()]) == (tmp_path / "cube.obj").resolve()
    with pytest.raises(FileNotFoundError, match="shape file 'no/such/dir/cone.obj' not found"):
        find_file("no/such/dir/cone.obj", what="shape file", also=[paths.shapes_dir()])


def test_a_body_finds_its_shape_file_by_name_in_the_shapes_folder(tmp_path, monkeypatch):
    from tmgym.bodies.registry import resolve_shape_path

    monkeypatch.setenv(paths.SHAPES_DIR_ENV, str(tmp_path))
    monkeypatch.chdir(tmp_path.parent)
    (tmp_path / "rock.obj").write_text("v 0 0 0\n")
    assert resolve_shape_path("../nowhere/rock.obj") == (tmp_path / "rock.obj").resolve()
    with pytest.raises(FileNotFoundError, match=r"'../nowhere/pebble.obj' not found .*real shape models are not in"):
        resolve_shape_path("../nowhere/pebble.obj")
