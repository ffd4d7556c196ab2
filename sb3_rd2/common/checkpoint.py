"""Crash-safe checkpoints: atomic writes of models and replay buffers, loads with clear errors, resumable training.

A checkpoint is written to a temporary file in the destination's directory, flushed to disk and then moved over
the destination with :func:`os.replace`, which is atomic on POSIX and Windows. A process killed at any moment
therefore leaves either the previous checkpoint or the new one, never a partial file. Files that belong together
(a model, its replay buffer and its normalisation statistics) are written into a fresh folder that then takes the
old folder's place (:func:`atomic_directory`), so that they are never from two different steps.
"""

from __future__ import annotations

import contextlib
import io
import os
import pathlib
import pickle
import shutil
import tempfile
import zipfile
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

AlgorithmT = TypeVar("AlgorithmT", bound=BaseAlgorithm)

#: File names used by :class:`AtomicCheckpointCallback` and :func:`resume_from` inside a checkpoint directory.
MODEL_FILE = "model.zip"
REPLAY_BUFFER_FILE = "replay_buffer.pkl"

#: Prefix of the temporary files; a process killed mid-write may leave one behind, never a partial checkpoint.
TEMP_PREFIX = ".tmp-"


def atomic_write(path: str | os.PathLike, write: Callable[[io.BufferedIOBase], Any]) -> pathlib.Path:
    """Call ``write(file)`` on a temporary file next to ``path``, then move it over ``path`` atomically.

    :param path: destination file; its directory is created when missing
    :param write: writes the whole content into the binary file object it is given
    :return: the destination path
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # what a killed writer of the same file left (one writer per file: a run folder belongs to one process)
    for stale in path.parent.glob(f"{TEMP_PREFIX}{path.name}.*"):
        with contextlib.suppress(FileNotFoundError):
            stale.unlink()
    fd, temp_name = tempfile.mkstemp(prefix=f"{TEMP_PREFIX}{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as file:
            write(file)
            file.flush()
            os.fsync(file.fileno())
        os.chmod(temp_name, _FILE_MODE)  # mkstemp's 0600, widened to what open() would have given
        os.replace(temp_name, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temp_name)
        raise
    _fsync_directory(path.parent)
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()

#: Suffixes of the folders :func:`atomic_directory` writes into and sets aside.
STAGING_SUFFIX, SET_ASIDE_SUFFIX = ".new", ".old"


@contextlib.contextmanager
def atomic_directory(directory: str | os.PathLike) -> Iterator[pathlib.Path]:
    """Write a folder's files together: yields a fresh sibling folder to write them into; when the block completes,
    that folder takes ``directory``'s place (the old folder is set aside, the new one renamed in, the old one
    removed). A process killed at any moment leaves the previous folder or the new one whole
    (:func:`recover_directory` puts a set-aside folder back); an exception in the block leaves the previous one.

    :param directory: the folder to replace (created when missing)
    """
    directory = pathlib.Path(directory)
    recover_directory(directory)
    staging = directory.with_name(directory.name + STAGING_SUFFIX)
    shutil.rmtree(staging, ignore_errors=True)  # an interrupted write's
    staging.mkdir(parents=True)
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    set_aside = directory.with_name(directory.name + SET_ASIDE_SUFFIX)
    if directory.exists():
        os.replace(directory, set_aside)
    os.replace(staging, directory)
    _fsync_directory(directory.parent)
    shutil.rmtree(set_aside, ignore_errors=True)


def recover_directory(directory: str | os.PathLike) -> pathlib.Path:
    """Finish what an :func:`atomic_directory` write killed between its renames left: the set-aside previous folder
    goes back where the new one did not arrive, and is removed where it did.

    :return: ``directory``
    """
    directory = pathlib.Path(directory)
    set_aside = directory.with_name(directory.name + SET_ASIDE_SUFFIX)
    if set_aside.exists():
        if directory.exists():
            shutil.rmtree(set_aside, ignore_errors=True)
        else:
            os.replace(set_aside, directory)
    return directory


def _fsync_directory(directory: pathlib.Path) -> None:
    # The rename itself is only durable once the directory entry is on disk (POSIX; a no-op elsewhere).
    if os.name != "posix":
        return
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _with_suffix(path: str | os.PathLike, suffix: str) -> pathlib.Path:
    # SB3 appends the suffix to a path without one; do the same so that ``Algo.load(path)`` finds the file.
    path = pathlib.Path(path)
    return path if path.suffix else path.with_name(f"{path.name}.{suffix}")


def atomic_save(model: BaseAlgorithm, path: str | os.PathLike) -> pathlib.Path:
    """Save ``model`` like ``model.save(path)``, atomically.

    :param model: the model to save
    :param path: destination; ``.zip`` is appended when it has no suffix, as SB3 does
    :return: the path written
    """
    return atomic_write(_with_suffix(path, "zip"), model.save)


def atomic_save_replay_buffer(model: OffPolicyAlgorithm, path: str | os.PathLike) -> pathlib.Path:
    """Save the replay buffer of ``model`` like ``model.save_replay_buffer(path)``, atomically.

    :param model: an off-policy model with a replay buffer
    :param path: destination; ``.pkl`` is appended when it has no suffix, as SB3 does
    :return: the path written
    """
    if not isinstance(model, OffPolicyAlgorithm) or model.replay_buffer is None:
        raise TypeError(f"model must be an off-policy algorithm with a replay buffer, got {type(model).__name__}")
    return atomic_write(_with_suffix(path, "pkl"), model.save_replay_buffer)


def check_model_archive(path: str | os.PathLike) -> pathlib.Path:
    """Check that ``path`` is a complete SB3 model archive, without loading it.

    :param path: the model file (``.zip`` is tried when the path has no suffix and does not exist)
    :return: the path of the archive
    :raises ValueError: naming the path and what was expected, for a missing, truncated or corrupt file
    """
    path = pathlib.Path(path)
    if not path.exists() and not path.suffix:
        path = _with_suffix(path, "zip")
    expected = "expected an SB3 model archive (a zip with a 'data' entry, as written by model.save or atomic_save)"
    if not path.is_file():
        raise ValueError(f"checkpoint {str(path)!r} does not exist or is not a file; {expected}")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"checkpoint {str(path)!r} is not a zip archive (truncated or corrupt?); {expected}")
    try:
        with zipfile.ZipFile(path) as archive:
            if "data" not in archive.namelist():
                raise ValueError(
                    f"checkpoint {str(path)!r} has no 'data' entry (truncated, corrupt or not a model); {expected}"
                )
            broken = archive.testzip()
    except (zipfile.BadZipFile, OSError, EOFError) as error:
        raise ValueError(f"checkpoint {str(path)!r} cannot be read ({error}); {expected}") from error
    if broken is not None:
        raise ValueError(f"checkpoint {str(path)!r} is corrupt (bad CRC in {broken!r}); {expected}")
    return path


def load_checkpoint(algo_class: type[AlgorithmT], path: str | os.PathLike, **kwargs: Any) -> AlgorithmT:
    """Load a model saved by :func:`atomic_save` (or ``model.save``), with a clear error for a bad file.

    :param algo_class: the algorithm class, e.g. ``RD2`` or ``DDPG``
    :param path: the model file
    :param kwargs: passed to ``algo_class.load`` (``env``, ``device``, ``custom_objects``, changed attributes)
    :raises ValueError: naming the path and what was expected, for a missing, truncated or corrupt file
    """
    path = check_model_archive(path)
    try:
        return algo_class.load(path, **kwargs)
    except (zipfile.BadZipFile, EOFError, pickle.UnpicklingError, RuntimeError, KeyError) as error:
        raise ValueError(
            f"checkpoint {str(path)!r} could not be loaded as {algo_class.__name__} ({type(error).__name__}: {error})"
        ) from error


def load_replay_buffer_checkpoint(model: OffPolicyAlgorithm, path: str | os.PathLike) -> None:
    """Load a replay buffer saved by :func:`atomic_save_replay_buffer` into ``model``, with a clear error.

    :param model: an off-policy model
    :param path: the pickle file
    :raises ValueError: naming the path and what was expected, for a missing, truncated or corrupt file
    """
    path = pathlib.Path(path)
    if not path.exists() and not path.suffix:
        path = _with_suffix(path, "pkl")
    expected = "expected a replay buffer pickle written by save_replay_buffer or atomic_save_replay_buffer"
    if not path.is_file():
        raise ValueError(f"replay buffer {str(path)!r} does not exist or is not a file; {expected}")
    try:
        model.load_replay_buffer(path)
    except (EOFError, pickle.UnpicklingError, AssertionError, AttributeError, ValueError) as error:
        raise ValueError(
            f"replay buffer {str(path)!r} cannot be loaded ({type(error).__name__}: {error}); {expected}"
        ) from error


def load_matching_replay_buffer(model: OffPolicyAlgorithm, path: str | os.PathLike, settings: dict[str, Any]) -> list[str]:
    """Load the replay buffer at ``path`` into ``model``: as it is, cut anew into windows where only its layout
    contradicts ``settings`` and it can be (RD2's ``relaid_out``), else not at all.

    A sequence replay is cut into windows of ``sequence_length`` with an ``n_step`` look-ahead, and its n-step
    returns and priorities are computed with ``gamma`` and ``priority_alpha``, when it is filled; a buffer loaded
    under other values would silently keep the old ones, so the model then keeps the fresh, empty buffer built for
    the new ones; so does a buffer filled by another number of envs (its columns) or with other observation or action
    shapes. ``buffer_size`` is not compared (the buffer stores it per env).

    :param model: an off-policy model, its buffer built for ``settings``
    :param path: the pickle file
    :param settings: the hyperparameters the model now has
    :return: the names of the settings the saved buffer contradicts (empty: the loaded buffer was kept)
    """
    fresh = model.replay_buffer
    load_replay_buffer_checkpoint(model, path)
    loaded = model.replay_buffer
    mismatched = sorted(
        name
        for name, value in settings.items()
        if name != "buffer_size" and hasattr(loaded, name) and getattr(loaded, name) != value
    )
    # its columns are the envs it was filled by, its rows their observations and actions
    for name in ("n_envs", "obs_shape", "action_dim"):
        if getattr(loaded, name, None) != getattr(fresh, name, None):
            mismatched.append(name)
    relaid_out = getattr(loaded, "relaid_out", None)
    if mismatched and relaid_out is not None and set(mismatched) <= set(loaded.LAYOUT_SETTINGS):  # type: ignore[union-attr]
        model.replay_buffer = relaid_out(**{name: settings[name] for name in mismatched})  # the same transitions, cut anew
        return []
    if mismatched:
        model.replay_buffer = fresh
    return mismatched


class AtomicCheckpointCallback(BaseCallback):
    """Save the model (and optionally its replay buffer) atomically every ``save_freq`` environment steps.

    Unlike SB3's ``CheckpointCallback`` it keeps one checkpoint, ``<save_path>/model.zip`` (and
    ``replay_buffer.pkl``), overwritten atomically, so that :func:`resume_from` always finds a complete one.

    :param save_freq: save every this many environment steps (summed over the envs of a VecEnv)
    :param save_path: the checkpoint directory
    :param save_replay_buffer: also save the replay buffer (off-policy algorithms)
    :param save_on_training_end: also save when ``learn`` returns
    :param verbose: 1 prints each save
    """

    def __init__(
        self,
        save_freq: int,
        save_path: str | os.PathLike,
        save_replay_buffer: bool = False,
        save_on_training_end: bool = True,
        verbose: int = 0,
    ):
        super().__init__(verbose)
        if save_freq < 1:
            raise ValueError(f"save_freq must be >= 1 environment step, got {save_freq}")
        self.save_freq = save_freq
        self.save_path = pathlib.Path(save_path)
        self.save_replay_buffer = save_replay_buffer
        self.save_on_training_end = save_on_training_end
        self._last_save_timesteps = 0

    def _on_training_start(self) -> None:
        self._last_save_timesteps = self.num_timesteps

    def _on_step(self) -> bool:
        if self.num_timesteps - self._last_save_timesteps >= self.save_freq:
            self.save()
        return True

    def _on_training_end(self) -> None:
        if self.save_on_training_end and self.num_timesteps != self._last_save_timesteps:
            self.save()

    def save(self) -> None:
        """Write the checkpoint now; the replay buffer first, so that a model file never points past its buffer."""
        if self.save_replay_buffer and isinstance(self.model, OffPolicyAlgorithm):
            atomic_save_replay_buffer(self.model, self.save_path / REPLAY_BUFFER_FILE)
        atomic_save(self.model, self.save_path / MODEL_FILE)
        self._last_save_timesteps = self.num_timesteps
        if self.verbose >= 1:
            print(f"Saved checkpoint at {self.num_timesteps} steps to {self.save_path}")


def resume_from(algo_class: type[AlgorithmT], save_path: str | os.PathLike, **kwargs: Any) -> AlgorithmT:
    """Load the checkpoint an :class:`AtomicCheckpointCallback` wrote, replay buffer included when present.

    Continue with ``model.learn(remaining, reset_num_timesteps=False)``: ``num_timesteps`` goes on from the
    checkpoint.

    :param algo_class: the algorithm class
    :param save_path: the checkpoint directory given to the callback
    :param kwargs: passed to ``algo_class.load`` (``env`` is needed to continue training)
    :raises ValueError: when the directory holds no loadable checkpoint
    """
    save_path = pathlib.Path(save_path)
    model = load_checkpoint(algo_class, save_path / MODEL_FILE, **kwargs)
    buffer_path = save_path / REPLAY_BUFFER_FILE
    if isinstance(model, OffPolicyAlgorithm) and buffer_path.exists():
        load_replay_buffer_checkpoint(model, buffer_path)
    return model
