"""A damaged robot folder (robots/<name>/robot.toml) is one line, like every other input (issue 14)."""

import pytest

from modelac_cli.errors import InputError


@pytest.mark.parametrize("joints", ['names = 5\nu0 = [0]\nu1 = [1]', 'names = ["a"]\nu0 = ["x"]\nu1 = [1]', 'names = ["a"]\nu0 = [[0]]\nu1 = [1]'])
def test_a_damaged_robot_folder_is_one_line(tmp_path, monkeypatch, joints):
    from modelac_cli.backends import spec

    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "robot.toml").write_text(f"backend = 'pybullet'\n[joints]\n{joints}\n")
    monkeypatch.setattr(spec, "robots_root", lambda: tmp_path)
    with pytest.raises(InputError, match=r"\[joints\]"):
        spec.load_robot("bad")
