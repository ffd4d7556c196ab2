"""Atomic checkpoints: complete or absent, never partial; clear errors for bad files; resumable training."""

from __future__ import annotations

import os
import pathlib

import numpy as np
import pytest
from stable_baselines3 import DDPG

from sb3_rd2.common.checkpoint import (
    MODEL_FILE,
    REPLAY_BUFFER_FILE,
    TEMP_PREFIX,
    AtomicCheckpointCallback,
    atomic_save,
    atomic_save_replay_buffer,
    atomic_write,
    check_model_archive,
    load_checkpoint,
    load_replay_buffer_checkpoint,
    resume_from,
)

TINY = dict(learning_starts=20, buffer_size=2_000, batch_size=16, policy_kwargs=dict(net_arch=[8]), seed=0)


@pytest.fixture
def model() -> DDPG:
    return DDPG("MlpPolicy", "Pendulum-v1", **TINY)


def test_atomic_save_roundtrip(model: DDPG, tmp_path: pathlib.Path) -> None:
    path = atomic_save(model, tmp_path / "sub" / "model")
    assert path == tmp_path / "sub" / "model.zip"
    loaded = load_checkpoint(DDPG, path)
    obs = np.zeros((1, 3), dtype=np.float32)
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    assert [p.name for p in path.parent.iterdir()] == ["model.zip"]


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda p: p.unlink(), "does not exist"),
        (lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]), "not a zip archive|truncated"),
        (lambda p: p.write_bytes(b"not a zip at all"), "not a zip archive"),
    ],
    ids=["missing", "truncated", "garbage"],
)
def test_bad_checkpoint_gives_clear_error(model: DDPG, tmp_path: pathlib.Path, damage, message: str) -> None:
    path = atomic_save(model, tmp_path / "model.zip")
    damage(path)
    with pytest.raises(ValueError, match=message) as info:
        load_checkpoint(DDPG, path)
    assert str(path) in str(info.value) and "expected an SB3 model archive" in str(info.value)


def test_flipped_byte_is_reported_as_corrupt(model: DDPG, tmp_path: pathlib.Path) -> None:
    path = atomic_save(model, tmp_path / "model.zip")
    data = bytearray(path.read_bytes())
    # Flip a byte inside the stored policy weights (the middle of the archive), leaving the directory intact.
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"corrupt|cannot be read|could not be loaded"):
        load_checkpoint(DDPG, path)


def test_zip_without_model_data_is_rejected(tmp_path: pathlib.Path) -> None:
    import zipfile

    path = tmp_path / "other.zip"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("readme.txt", "hello")
    with pytest.raises(ValueError, match="no 'data' entry"):
        check_model_archive(path)


def test_crash_mid_write_keeps_old_checkpoint(model: DDPG, tmp_path: pathlib.Path, monkeypatch) -> None:
    path = atomic_save(model, tmp_path / "model.zip")
    before = path.read_bytes()

    def crashing_save(file) -> None:
        file.write(b"PK\x03\x04 half an archive")
        raise KeyboardInterrupt  # the process is interrupted in the middle of writing

    monkeypatch.setattr(model, "save", crashing_save)
    with pytest.raises(KeyboardInterrupt):
        atomic_save(model, path)
    assert path.read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(TEMP_PREFIX)]
    load_checkpoint(DDPG, path)


def test_killed_writer_leaves_old_checkpoint(tmp_path: pathlib.Path) -> None:
    """A real process SIGKILLed while writing: the destination still holds the previous content."""
    import signal
    import subprocess
    import sys
    import time

    path = tmp_path / "blob.bin"
    atomic_write(path, lambda f: f.write(b"old"))
    script = (
        "import sys, time\n"
        "from sb3_rd2.common.checkpoint import atomic_write\n"
        "def slow(f):\n"
        "    f.write(b'new-partial'); f.flush(); print('writing', flush=True); time.sleep(60)\n"
        f"atomic_write({str(path)!r}, slow)\n"
    )
    process = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE)
    assert process.stdout is not None
    assert process.stdout.readline().strip() == b"writing"
    os.kill(process.pid, signal.SIGKILL)
    process.wait(timeout=10)
    time.sleep(0.1)
    assert path.read_bytes() == b"old"


def test_replay_buffer_roundtrip_and_errors(model: DDPG, tmp_path: pathlib.Path) -> None:
    model.learn(40)
    path = atomic_save_replay_buffer(model, tmp_path / "buffer")
    assert path.name == "buffer.pkl"
    other = DDPG("MlpPolicy", "Pendulum-v1", **TINY)
    load_replay_buffer_checkpoint(other, path)
    assert other.replay_buffer.size() == model.replay_buffer.size() == 40
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match=r"replay buffer .* cannot be loaded"):
        load_replay_buffer_checkpoint(other, path)
    with pytest.raises(ValueError, match="does not exist"):
        load_replay_buffer_checkpoint(other, tmp_path / "nothing.pkl")


def test_callback_saves_and_training_resumes(tmp_path: pathlib.Path) -> None:
    model = DDPG("MlpPolicy", "Pendulum-v1", **TINY)
    callback = AtomicCheckpointCallback(save_freq=25, save_path=tmp_path, save_replay_buffer=True)
    model.learn(60, callback=callback)
    assert (tmp_path / MODEL_FILE).is_file() and (tmp_path / REPLAY_BUFFER_FILE).is_file()

    resumed = resume_from(DDPG, tmp_path, env=model.get_env())
    assert resumed.num_timesteps == 60
    assert resumed.replay_buffer.size() == 60
    resumed.learn(30, reset_num_timesteps=False, callback=AtomicCheckpointCallback(25, tmp_path, save_replay_buffer=True))
    assert resumed.num_timesteps == 90
    again = resume_from(DDPG, tmp_path, env=model.get_env())
    assert again.num_timesteps == 90 and again.replay_buffer.size() == 90


def test_callback_rejects_bad_frequency(tmp_path: pathlib.Path) -> None:
    with pytest.raises(ValueError, match="save_freq"):
        AtomicCheckpointCallback(0, tmp_path)


def test_a_killed_writers_leftover_goes_with_the_next_write_and_files_get_the_umask_mode(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "blob.bin"
    leftover = tmp_path / f"{TEMP_PREFIX}blob.bin.abc123"  # what a SIGKILLed atomic_write of the same file leaves
    leftover.write_bytes(b"partial")
    other = tmp_path / f"{TEMP_PREFIX}other.bin.abc123"  # another file's: not ours to remove
    other.write_bytes(b"partial")
    atomic_write(path, lambda f: f.write(b"new"))
    assert path.read_bytes() == b"new" and not leftover.exists() and other.exists()
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's 0600


def test_a_checkpoint_folder_holds_one_step_when_its_write_is_interrupted(model: DDPG, tmp_path, monkeypatch) -> None:
    from sb3_rd2.training.run_dir import checkpoint_files, save_checkpoint

    folder = tmp_path / "checkpoint"
    model.learn(40)
    save_checkpoint(model, folder)
    model.learn(40, reset_num_timesteps=False)

    def interrupted(file) -> None:  # the model is the last file written: the replay is already new by then
        raise KeyboardInterrupt

    monkeypatch.setattr(model, "save", interrupted)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(model, folder)
    model_file, buffer = checkpoint_files(folder)
    other = load_checkpoint(DDPG, model_file)
    assert buffer is not None
    load_replay_buffer_checkpoint(other, buffer)
    assert other.num_timesteps == 40 and other.replay_buffer.size() == 40  # both from the first checkpoint
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint"]


def test_a_folder_swap_cut_between_its_renames_is_finished_on_the_next_read(tmp_path: pathlib.Path) -> None:
    from sb3_rd2.common.checkpoint import SET_ASIDE_SUFFIX, atomic_directory, recover_directory

    folder = tmp_path / "best"
    with atomic_directory(folder) as new:
        (new / "a").write_text("1")
    folder.rename(tmp_path / f"best{SET_ASIDE_SUFFIX}")  # killed after setting the old folder aside
    assert (recover_directory(folder) / "a").read_text() == "1"
    (tmp_path / f"best{SET_ASIDE_SUFFIX}").mkdir()  # killed after the new folder arrived
    recover_directory(folder)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best"]
    with pytest.raises(RuntimeError), atomic_directory(folder) as new:
        (new / "a").write_text("2")
        raise RuntimeError("failed half-way")
    assert (folder / "a").read_text() == "1" and sorted(p.name for p in tmp_path.iterdir()) == ["best"]


def test_corrupt_normalisation_statistics_are_a_clear_error(tmp_path: pathlib.Path) -> None:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_rd2.training.run_dir import load_model_checkpoint, save_checkpoint

    env = VecNormalize(make_vec_env("Pendulum-v1", n_envs=1, seed=0))
    model = DDPG("MlpPolicy", env, **TINY)
    model_file = save_checkpoint(model, tmp_path / "checkpoint")
    statistics = tmp_path / "checkpoint" / "vecnormalize.pkl"
    statistics.write_bytes(statistics.read_bytes()[:20])
    with pytest.raises(ValueError, match=r"normalisation statistics .*vecnormalize.pkl.* cannot be loaded"):
        load_model_checkpoint(model_file, DDPG, env, device="cpu")


def test_a_replay_filled_by_another_number_of_envs_is_not_loaded(tmp_path: pathlib.Path) -> None:
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_rd2.common.checkpoint import load_matching_replay_buffer

    one = DDPG("MlpPolicy", make_vec_env("Pendulum-v1", n_envs=1, seed=0), **TINY)
    one.learn(30)
    path = atomic_save_replay_buffer(one, tmp_path / "buffer.pkl")
    two = DDPG("MlpPolicy", make_vec_env("Pendulum-v1", n_envs=2, seed=0), **TINY)
    fresh = two.replay_buffer
    assert load_matching_replay_buffer(two, path, {"gamma": two.gamma}) == ["n_envs"]
    assert two.replay_buffer is fresh  # the run keeps the buffer built for its envs


def test_a_sequence_replay_of_another_layout_is_cut_anew_not_dropped(tmp_path: pathlib.Path) -> None:
    from sb3_rd2 import RD2
    from sb3_rd2.common.checkpoint import load_matching_replay_buffer

    def rd2(m: int, n: int) -> RD2:
        return RD2("LSTMPolicy", "Pendulum-v1", sequence_length=m, n_step=n, buffer_size=2000, learning_starts=10**6,
                   policy_kwargs=dict(net_arch=[8], lstm_hidden_size=8), seed=0)  # fmt: skip

    first = rd2(8, 3)
    first.learn(300)
    path = atomic_save_replay_buffer(first, tmp_path / "buffer.pkl")
    other = rd2(4, 2)  # what a PBT exploit or -i with explored settings builds
    assert load_matching_replay_buffer(other, path, {"sequence_length": 4, "n_step": 2, "gamma": other.gamma}) == []
    buffer = other.replay_buffer
    assert (buffer.sequence_length, buffer.n_step) == (4, 2)
    assert buffer.stored_transitions() == first.replay_buffer.stored_transitions() and buffer.n_windows > 0
