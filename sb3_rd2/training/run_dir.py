"""A run's folder: the one place that knows its file names (and those of a PBT segment's checkpoint).

Run folder layout (:class:`RunDir`)::

    run_dir/
        hyperparams.yml    the entry actually used (after overrides)
        evaluations.csv    timesteps, mean_return, std_return, success_rate, n_episodes (one row per evaluation)
        checkpoint/        the latest checkpoint (a checkpoint folder, below)
        <model file>       the final model (the name of a checkpoint's model file)
        vecnormalize.pkl   the final normalisation statistics (when ``normalize`` is set)
        best/              the best evaluated model so far: its model file, its normalisation statistics and
                           best.json (the evaluation row that selected it)
        monitor/           SB3's Monitor files, one per training env (cut back to the checkpoint and appended to
                           on resume)
        tb/                TensorBoard logs
        done.json          written last: the run is finished

A checkpoint folder holds the model (:data:`~sb3_rd2.common.checkpoint.MODEL_FILE`), the replay buffer
(:data:`~sb3_rd2.common.checkpoint.REPLAY_BUFFER_FILE`) of an off-policy model, the VecNormalize statistics and, in
a run folder, the episodes each Monitor file held (:data:`MONITOR_ROWS_FILE`); the model is written last, so a
folder whose model exists is complete. A PBT segment's checkpoint is such a folder,
``<checkpoint dir>/member_<member>/trial_<trial>/`` (:func:`segment_checkpoint_dir`).
"""

from __future__ import annotations

import csv
import functools
import io
import json
import pickle
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.vec_env import VecEnv

# sb3_rd2.common.checkpoint imports SB3 (and torch); it is imported where it is used so that the command line's
# help, which imports this package, stays fast.

#: Columns of the evaluation log.
EVAL_COLUMNS = ("timesteps", "mean_return", "std_return", "success_rate", "n_episodes")
VEC_NORMALIZE_FILE = "vecnormalize.pkl"
#: a checkpoint's record of the episodes each Monitor file held at its step
MONITOR_ROWS_FILE = "monitor_rows.json"
#: SB3's Monitor files start with a JSON comment line and the CSV header
_MONITOR_HEADER_LINES = 2


def vec_normalize_file(model_file: str | Path) -> Path | None:
    """The ``VecNormalize`` statistics a saved model was trained under, or ``None``: ``<name>_vecnormalize.pkl``
    beside ``<name>.zip`` (one folder can then hold several normalised models, as ``sb3_rd2/policies/`` does), else
    the folder's ``vecnormalize.pkl`` (a run folder, its ``best/`` and ``checkpoint/`` folders).

    :param model_file: the model's zip
    """
    model_file = Path(model_file)
    own = model_file.with_name(f"{model_file.stem}_{VEC_NORMALIZE_FILE}")
    for statistics in (own, model_file.parent / VEC_NORMALIZE_FILE):
        if statistics.is_file():
            return statistics
    return None


def env_folder_name(env_id: str) -> str:
    """An env id as a folder name in a run's default path (``rd2_envs/PegInHole-L1-v0`` -> ``rd2_envs_PegInHole-L1-v0``)."""
    return env_id.replace("/", "_")


class RunDir:
    """The files of one run (see the module docstring for the layout).

    :param path: the run folder
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"

    @property
    def evaluations(self) -> Path:
        """The evaluation log."""
        return self.path / "evaluations.csv"

    @property
    def done(self) -> Path:
        """Written last: the run is finished."""
        return self.path / "done.json"

    @property
    def model(self) -> Path:
        """The final model."""
        from sb3_rd2.common.checkpoint import MODEL_FILE

        return self.path / MODEL_FILE

    @property
    def vec_normalize(self) -> Path:
        """The final VecNormalize statistics."""
        return self.path / VEC_NORMALIZE_FILE

    @property
    def best(self) -> Path:
        """The best evaluated model's folder (its model file, normalisation statistics and evaluation row)."""
        return self.path / "best"

    @property
    def best_model(self) -> Path:
        """The best evaluated model: the highest success rate, then the highest mean return."""
        from sb3_rd2.common.checkpoint import MODEL_FILE

        return self.best / MODEL_FILE

    @property
    def hyperparams(self) -> Path:
        """The entry the run used."""
        return self.path / "hyperparams.yml"

    @property
    def checkpoint(self) -> Path:
        """The checkpoint folder (the latest evaluated step)."""
        return self.path / "checkpoint"

    @property
    def monitor(self) -> Path:
        """SB3's Monitor files."""
        return self.path / "monitor"

    @property
    def tensorboard(self) -> Path:
        """TensorBoard logs."""
        return self.path / "tb"

    # --- state ---

    def is_finished(self) -> bool:
        """Whether the run completed (``done`` is written last)."""
        return self.done.exists()

    def mark_done(self, **record: Any) -> None:
        """Write the ``done`` record (algorithm, env, seed, timesteps ...): the run is finished."""
        from sb3_rd2.common.checkpoint import atomic_write

        atomic_write(self.done, lambda file: file.write(json.dumps(record).encode()))

    def done_record(self) -> dict[str, Any]:
        """What :meth:`mark_done` wrote (``{}`` for an unfinished run)."""
        return json.loads(self.done.read_text()) if self.is_finished() else {}

    def write_hyperparams(self, hyperparams: dict[str, Any]) -> None:
        """Record the entry the run uses."""
        from sb3_rd2.common.checkpoint import atomic_write

        text = yaml.safe_dump(hyperparams, sort_keys=True)
        atomic_write(self.hyperparams, lambda file: file.write(text.encode()))

    # --- the evaluation log ---

    def read_evaluations(self) -> list[dict[str, float]]:
        """Rows of the evaluation log as floats (``success_rate`` is NaN for envs without ``is_success``)."""
        return read_evaluations(self.evaluations)

    def write_evaluations(self, rows: list[dict[str, float]]) -> None:
        """Write the evaluation log atomically (a resumed run rewrites it up to its checkpoint)."""
        write_evaluations(self.evaluations, rows)

    def append_evaluation(self, row: dict[str, float]) -> None:
        """Append one evaluation row (atomically rewrites the small log)."""
        self.write_evaluations([*self.read_evaluations(), row])

    # --- models ---

    def save_checkpoint(self, model: BaseAlgorithm) -> Path:
        """Write the run's checkpoint folder (see :func:`save_checkpoint`), with the episodes each Monitor file
        holds at this step (:meth:`cut_monitor_back`)."""
        return save_checkpoint(model, self.checkpoint, records={MONITOR_ROWS_FILE: monitor_rows(self.monitor)})

    def has_checkpoint(self) -> bool:
        """Whether a complete checkpoint exists."""
        return checkpoint_files(self.checkpoint)[0].exists()

    def cut_monitor_back(self) -> None:
        """Cut each Monitor file back to the episodes it held when the checkpoint was written.

        A run resumed from its checkpoint steps again from there, so the episodes an interrupted run recorded after
        its checkpoint would be counted twice. The checkpoint records each file's episodes
        (:data:`MONITOR_ROWS_FILE`); a checkpoint without the record leaves the files as they are. Each file is
        rewritten atomically; a last line cut short by a kill goes too.
        """
        from sb3_rd2.common.checkpoint import atomic_write, recover_directory

        record = recover_directory(self.checkpoint) / MONITOR_ROWS_FILE
        if not record.exists():
            return
        for name, rows in json.loads(record.read_text()).items():
            path = self.monitor / name
            if not path.exists():
                continue
            lines = path.read_text().splitlines(keepends=True)
            kept = lines[: _MONITOR_HEADER_LINES + int(rows)]
            if kept != lines or (kept and not kept[-1].endswith("\n")):
                text = "".join(line for line in kept if line.endswith("\n")).encode()
                atomic_write(path, functools.partial(_write_bytes, text))

    def checkpoint_step(self) -> int:
        """The step the checkpoint was taken at (its model's ``num_timesteps``, read without loading the model)."""
        import zipfile

        with zipfile.ZipFile(checkpoint_files(self.checkpoint)[0]) as archive:
            return int(json.loads(archive.read("data"))["num_timesteps"])

    def load_checkpoint(self, algo_class: type[BaseAlgorithm], env: VecEnv, device: str) -> BaseAlgorithm | None:
        """The checkpointed model attached to ``env`` (replay buffer and normalisation included), or ``None``."""
        from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

        from sb3_rd2.common.checkpoint import load_replay_buffer_checkpoint

        model_file, buffer = checkpoint_files(self.checkpoint)
        if not model_file.exists():
            return None
        model = load_model_checkpoint(model_file, algo_class, env, device)
        if isinstance(model, OffPolicyAlgorithm) and buffer is not None:
            load_replay_buffer_checkpoint(model, buffer)
        return model

    def best_row(self) -> dict[str, float] | None:
        """The evaluation row of the best model so far, or ``None`` before the first."""
        from sb3_rd2.common.checkpoint import recover_directory

        record = recover_directory(self.best) / "best.json"
        return json.loads(record.read_text()) if record.exists() and self.best_model.exists() else None

    def save_if_best(self, model: BaseAlgorithm, row: dict[str, float]) -> bool:
        """Keep ``model`` as the best model when its evaluation ``row`` beats the best one so far.

        Rows are ranked by success rate (an env without ``is_success`` by mean return alone), ties by mean
        return; an equal row keeps the earlier model. A run selected this way is reported on fresh episodes: the
        maximum over noisy evaluations overstates the selected model's rate.

        :return: whether ``model`` was kept
        """
        from sb3_rd2.common.checkpoint import MODEL_FILE, atomic_directory, atomic_save, atomic_write

        best = self.best_row()
        if best is not None and not _rank(row) > _rank(best):
            return False
        with atomic_directory(self.best) as folder:  # the model, its statistics and its row, together
            _save_vec_normalize(model, folder / VEC_NORMALIZE_FILE)
            atomic_save(model, folder / MODEL_FILE)
            atomic_write(folder / "best.json", lambda file: file.write(json.dumps(row).encode()))
        return True

    def save_final(self, model: BaseAlgorithm) -> Path:
        """Write the final model and its normalisation statistics; return the model's path."""
        from sb3_rd2.common.checkpoint import atomic_save

        _save_vec_normalize(model, self.vec_normalize)
        return atomic_save(model, self.model)


def _write_bytes(data: bytes, file: io.BufferedIOBase) -> None:
    file.write(data)


def _rank(row: dict[str, float]) -> tuple[float, float]:
    """An evaluation row's rank for :meth:`RunDir.save_if_best`: success rate (NaN lowest), then mean return."""
    success = row["success_rate"]
    return (float("-inf") if success != success else success, row["mean_return"])


def read_evaluations(path: str | Path) -> list[dict[str, float]]:
    """Rows of an evaluation log as floats (``success_rate`` is NaN for envs without ``is_success``)."""
    path = Path(path)
    if not path.exists():
        return []
    with path.open(newline="") as file:
        return [{key: float(value) for key, value in row.items()} for row in csv.DictReader(file)]


def write_evaluations(path: str | Path, rows: list[dict[str, float]]) -> None:
    """Write ``rows`` to ``path`` atomically."""
    from sb3_rd2.common.checkpoint import atomic_write

    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=EVAL_COLUMNS)
    writer.writeheader()
    writer.writerows({**row, "timesteps": int(row["timesteps"]), "n_episodes": int(row["n_episodes"])} for row in rows)
    atomic_write(path, lambda file: file.write(text.getvalue().encode()))


def monitor_rows(folder: Path) -> dict[str, int]:
    """The complete episode rows of each SB3 Monitor file in ``folder`` (a line the writer has not finished is
    not one)."""
    counts = {}
    for path in sorted(folder.glob("*.monitor.csv")):
        lines = path.read_text().splitlines(keepends=True)[_MONITOR_HEADER_LINES:]
        counts[path.name] = sum(line.endswith("\n") for line in lines)
    return counts


def save_checkpoint(model: BaseAlgorithm, directory: str | Path, records: dict[str, Any] | None = None) -> Path:
    """Write a checkpoint folder atomically as a whole (:func:`~sb3_rd2.common.checkpoint.atomic_directory`): the
    replay buffer, the normalisation statistics and the model are always from the same step.

    :param records: JSON files to write beside the model, by file name
    :return: the model file
    """
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    from sb3_rd2.common.checkpoint import (
        MODEL_FILE,
        REPLAY_BUFFER_FILE,
        atomic_directory,
        atomic_save,
        atomic_save_replay_buffer,
    )

    directory = Path(directory)
    with atomic_directory(directory) as folder:
        if isinstance(model, OffPolicyAlgorithm) and model.replay_buffer is not None:
            atomic_save_replay_buffer(model, folder / REPLAY_BUFFER_FILE)
        _save_vec_normalize(model, folder / VEC_NORMALIZE_FILE)
        for name, record in (records or {}).items():
            (folder / name).write_text(json.dumps(record))
        atomic_save(model, folder / MODEL_FILE)
    return directory / MODEL_FILE


def checkpoint_files(directory: str | Path) -> tuple[Path, Path | None]:
    """The model file of a checkpoint folder and its replay buffer file (``None`` when there is none), after
    finishing a folder swap that an interruption cut short (:func:`~sb3_rd2.common.checkpoint.recover_directory`)."""
    from sb3_rd2.common.checkpoint import MODEL_FILE, REPLAY_BUFFER_FILE, recover_directory

    directory = recover_directory(directory)
    buffer = directory / REPLAY_BUFFER_FILE
    return directory / MODEL_FILE, buffer if buffer.exists() else None


def load_model_checkpoint(
    model_file: str | Path, algo_class: type[BaseAlgorithm], env: VecEnv, device: str, **kwargs: Any
) -> BaseAlgorithm:
    """Load a checkpoint's model onto ``env``; a VecNormalize ``env`` gets the statistics saved beside the model.

    :param model_file: the model file of a checkpoint folder
    :param algo_class: the algorithm class
    :param env: the env to continue on
    :param device: torch device
    :param kwargs: attributes to change on load (passed to ``algo_class.load``)
    :raises ValueError: for a model that cannot be loaded
    """
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_rd2.common.checkpoint import load_checkpoint

    statistics = vec_normalize_file(model_file)
    if isinstance(env, VecNormalize) and statistics is not None:
        try:
            saved = VecNormalize.load(str(statistics), env.venv)
        except Exception as error:  # a truncated or foreign pickle: unpickling raises many kinds
            raise ValueError(
                f"the normalisation statistics {str(statistics)!r} beside {str(model_file)!r} cannot be loaded "
                f"({type(error).__name__}: {error}); remove the checkpoint folder to start again"
            ) from error
        env.obs_rms, env.ret_rms = saved.obs_rms, saved.ret_rms
    return load_checkpoint(algo_class, model_file, env=env, device=device, **kwargs)


def segment_checkpoint_dir(checkpoint_dir: str | Path, member: int, trial_number: int) -> Path:
    """The checkpoint folder of a PBT segment (trial ``trial_number`` of ``member``)."""
    return Path(checkpoint_dir) / f"member_{member:02d}" / f"trial_{trial_number:05d}"


def remove_segment_checkpoint(model_file: str | Path, replay_buffer: str | Path | None) -> None:
    """Delete a PBT segment's checkpoint (its folder, or the two files of the earlier flat layout)."""
    folder = Path(model_file).parent
    if folder.name.startswith("trial_"):
        shutil.rmtree(folder, ignore_errors=True)
        return
    for path in (model_file, replay_buffer):
        if path is not None:
            Path(path).unlink(missing_ok=True)


def _save_vec_normalize(model: BaseAlgorithm, path: Path) -> None:
    from sb3_rd2.common.checkpoint import atomic_write

    vec_normalize = model.get_vec_normalize_env()
    if vec_normalize is not None:  # VecNormalize.save pickles the wrapper the same way
        atomic_write(path, lambda file: pickle.dump(vec_normalize, file))
