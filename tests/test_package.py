"""The distribution as a user gets it: the wheel, its data files, the console script, the env registry."""

from __future__ import annotations

import subprocess
import sys
import sysconfig
import textwrap
import venv
import zipfile
from pathlib import Path

import pytest

import sb3_rd2
from sb3_rd2.cli import COMMANDS, main

REPO = Path(__file__).resolve().parents[1]


def test_help_lists_every_command(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out


@pytest.mark.parametrize("command", COMMANDS)
def test_each_command_has_help(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main([command, "--help"])
    assert exit_info.value.code == 0
    assert command in capsys.readouterr().out


@pytest.mark.parametrize("argv", [["no-such-command"], ["train", "--no-such-option"], ["--no-such-option"]])
def test_bad_command_line_is_one_line_and_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "error" in err


def test_console_script_is_installed() -> None:
    script = Path(sys.executable).parent / "rd2"
    result = subprocess.run([str(script), "--version"], capture_output=True, text=True, check=True)
    assert sb3_rd2.__version__ in result.stdout


def test_registration_does_not_import_pybullet_or_torch() -> None:
    # sb3_rd2.evaluation too: the CLI reads its condition and robot names to build every parser
    code = "import sys, rd2_envs, sb3_rd2, sb3_rd2.evaluation; print('pybullet' in sys.modules, 'torch' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.split() == ["False", "False"]


@pytest.mark.slow
def test_wheel_installs_and_works_outside_the_checkout(tmp_path: Path) -> None:
    """Build the wheel, install it into a new venv and use it from a folder that is not the checkout.

    The new venv gets the runtime dependencies through a path entry to this environment's site-packages (no
    second multi-GB install); the ``sb3_rd2`` and ``rd2_envs`` it imports must come from the wheel alone.
    """
    dist = tmp_path / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(dist), str(REPO)],
        check=True,
    )
    (wheel,) = dist.glob("sb3_rd2-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert any(name.startswith("rd2_envs/") for name in names)
    assert not any(name.startswith(("tests/", "benchmarks/")) for name in names)
    assert {f"sb3_rd2/configs/{algo}.yml" for algo in ("rd2", "apex_ddpg", "ddpg", "ppo_lstm")} <= set(names)

    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    target = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    # Only the dependencies: the editable finder of this checkout is a .pth *file*, which a plain path line skips.
    Path(target, "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", target, str(wheel)],
        check=True,
    )
    check = textwrap.dedent(
        f"""
        import gymnasium as gym, rd2_envs, sb3_rd2
        from sb3_rd2 import RD2
        assert sb3_rd2.__file__.startswith({target!r}), sb3_rd2.__file__
        assert rd2_envs.__file__.startswith({target!r}), rd2_envs.__file__
        env = gym.make("rd2_envs/PegInHole-L1-v0")
        obs, info = env.reset(seed=0)
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs.shape == (6,), obs.shape
        env.close()
        RD2("LSTMPolicy", "Pendulum-v1", learning_starts=0)
        from sb3_rd2.training import default_config_path, read_zoo_config
        assert read_zoo_config(default_config_path("rd2"), "rd2_envs/PegInHole-L1-v0")["n_envs"] == 2
        from sb3_rd2.zoo import register, train_arguments
        register()
        zoo_args = train_arguments(["--algo", "rd2", "--env", "rd2_envs/LapJoint-L1-v0"])
        assert zoo_args[-1].startswith({target!r}) and zoo_args[-1].endswith("rd2.yml"), zoo_args
        print("ok")
        """
    )
    workdir = tmp_path / "elsewhere"
    workdir.mkdir()
    result = subprocess.run([str(python), "-c", check], capture_output=True, text=True, cwd=workdir)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().endswith("ok")


def test_ctrl_c_is_one_line_and_exit_130(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import sb3_rd2.commands.compare

    def interrupted(args: object) -> int:
        raise KeyboardInterrupt

    monkeypatch.setattr(sb3_rd2.commands.compare, "run", interrupted)
    assert main(["compare", "--env", "Pendulum-v1", "--timesteps", "10"]) == 130
    assert capsys.readouterr().err.strip().splitlines() == ["rd2 compare: interrupted"]
