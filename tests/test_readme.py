"""The README's usage example runs as written (with a tiny budget)."""

import pathlib
import re

import pytest

README = pathlib.Path(__file__).resolve().parent.parent / "README.md"


@pytest.mark.slow
def test_readme_example_trains_saves_and_rolls_out(tmp_path, monkeypatch, capsys):
    block = re.search(r"```python\n(.*?)```", README.read_text(), re.S)
    assert block is not None, "README.md has no python example"
    code = block.group(1)
    assert "model.learn(400_000" in code and "learning_starts=2000" in code
    code = code.replace("model.learn(400_000", "model.learn(200").replace("learning_starts=2000", "learning_starts=50")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, str(README), "exec"), {"__name__": "readme_example"})
    assert (tmp_path / "rd2_lap_joint.zip").exists() and (tmp_path / "rd2_lap_joint_vecnormalize.pkl").exists()
    last_line = capsys.readouterr().out.strip().splitlines()[-1].split()
    assert last_line[0] in ("True", "False") and float(last_line[1]) >= 0.0
