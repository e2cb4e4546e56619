"""Sweep specs: every combination becomes the run `gp-ctc run` would make; a bad spec is exit 2
with the key named, before anything runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from gp_ctc.cli import build_parser, main
from gp_ctc.errors import InputError
from gp_ctc.run_flags import config_from_args
from gp_ctc.sweep import load_spec, parse_spec

GOOD = """
[sweep]
scenarios = ["gp-offline-unknown", "gp-online"]
robots = ["planar-2r", "ur5"]
active_points = [10, 50]
seeds = [0, 1, 2]
duration = 2.5
[sweep.options]
sensors = "encoder"
gp_query = "desired"
"""


def _spec(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return path


def test_every_combination_is_the_run_gp_ctc_run_makes(tmp_path):
    spec = load_spec(_spec(tmp_path, GOOD))
    assert len(spec.cells) == 2 * 2 * 2 * 3
    cell = spec.cells[-1]
    assert (cell.scenario, cell.robot, cell.active_points, cell.seed) == ("gp-online", "ur5", 50, 2)
    assert str(cell.folder) == "gp-online/ur5/m50/seed2"
    args = build_parser().parse_args(["run", "gp-online", "--robot", "ur5", "--active-points", "50",
                                      "--seed", "2", "--duration", "2.5", "--no-replay",
                                      "--sensors", "encoder", "--gp-query", "desired"])
    assert cell.config == config_from_args(args).resolved()
    assert len({c.folder for c in spec.cells}) == len(spec.cells)


def test_a_urdf_robot_is_found_next_to_the_spec_and_named_by_its_stem(tmp_path):
    from gp_ctc.arms.planar_2r import NOMINAL_URDF

    (tmp_path / "arms").mkdir()
    (tmp_path / "arms" / "my_arm.urdf").write_text(Path(NOMINAL_URDF).read_text())
    spec = load_spec(_spec(tmp_path, GOOD.replace('"ur5"', '"arms/my_arm.urdf"')))
    cell = spec.cells[-1]
    assert cell.robot == "my_arm" and cell.config.urdf == str((tmp_path / "arms" / "my_arm.urdf").resolve())


def test_paths_in_options_are_relative_to_the_spec(tmp_path):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "plant.toml").write_text("")
    spec = load_spec(_spec(tmp_path, GOOD.replace('sensors = "encoder"',
                                                  'package_dir = ["meshes"]\neffects = "plant.toml"')))
    config = spec.cells[0].config
    assert config.package_dirs == [str((tmp_path / "meshes").resolve())]
    assert config.effects == str((tmp_path / "plant.toml").resolve())


@pytest.mark.parametrize("change, key", [
    (("[sweep]", "[sweep]\nworkers = 2"), "sweep.workers"),
    (("[sweep]", "[other]\nx = 1\n[sweep]"), "other"),
    (('"gp-online"]', '"gp-onlin"]'), "sweep.scenarios[1]"),
    (('"ur5"', '"ur6"'), "sweep.robots[1]"),
    (('"ur5"', '"missing.urdf"'), "sweep.robots[1]"),
    (("seeds = [0, 1, 2]", "seeds = []"), "sweep.seeds"),
    (("seeds = [0, 1, 2]", "seeds = [0, 1, 1]"), "sweep.seeds"),
    (("seeds = [0, 1, 2]", 'seeds = [0, "1"]'), "sweep.seeds[1]"),
    (("seeds = [0, 1, 2]", "seeds = [0, -1]"), "sweep.seeds[1]"),
    (("seeds = [0, 1, 2]", "seeds = 3"), "sweep.seeds"),
    (("active_points = [10, 50]", "active_points = [10, 5000]"), "sweep.active_points[1]"),
    (("active_points = [10, 50]\n", ""), "sweep.active_points"),
    (("duration = 2.5", 'duration = "long"'), "sweep.duration"),
    (("duration = 2.5", "duration = 1e-6"), "sweep.duration"),
    (("duration = 2.5", "replay = 1"), "sweep.replay"),
    (('sensors = "encoder"', 'sensors = "camera"'), "sweep.options.sensors"),
    (('sensors = "encoder"', 'seed = 3'), "sweep.options.seed"),
    (('sensors = "encoder"', 'prior-mean = "rigid-body"'), "sweep.options.prior-mean"),
    (('sensors = "encoder"', 'prior_mean = "rigid-body"'), "sweep.options.prior_mean"),
    (('sensors = "encoder"', 'colour = "red"'), "sweep.options.colour"),
])
def test_a_bad_spec_names_its_key(tmp_path, change, key):
    old, new = change
    assert old in GOOD
    with pytest.raises(InputError) as info:
        load_spec(_spec(tmp_path, GOOD.replace(old, new, 1)))
    assert f"spec.toml: {key}:" in str(info.value)


def test_a_bad_spec_is_exit_2_before_anything_is_written(tmp_path, capsys):
    path = _spec(tmp_path, GOOD.replace('"ur5"', '"ur6"'))
    out = tmp_path / "sweep"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    assert "sweep.robots[1]" in capsys.readouterr().err
    assert not out.exists()
    assert main(["sweep", str(tmp_path / "absent.toml"), "--out", str(out)]) == 2
    (tmp_path / "broken.toml").write_text("[sweep\n")
    assert main(["sweep", str(tmp_path / "broken.toml"), "--out", str(out)]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert not out.exists()


def test_a_spec_without_a_sweep_table_is_refused(tmp_path):
    with pytest.raises(InputError, match="no \\[sweep\\] table"):
        parse_spec({}, tmp_path / "s.toml")
