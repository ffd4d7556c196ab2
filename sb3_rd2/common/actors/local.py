"""Actors as local processes: a ``multiprocessing`` queue for the steps, shared memory for the weights.

Each actor is a process started by a fork server (SB3's SubprocVecEnv default: no fork of a process that holds
torch threads) that has imported torch and this package once, so a second ``learn`` starts its actors quickly.
As with SubprocVecEnv, a script must start training under ``if __name__ == "__main__":``. Steps travel as chunks of
numpy arrays through one bounded queue (one pickled message per chunk, not per step). The learner writes each
new version of the weights once into a shared float32 array that every actor reads when the version counter
moved. An actor's traceback goes through a separate ``SimpleQueue``, written synchronously: the step queue's
feeder thread is not waited for at exit, so a message put on it just before the process dies can be lost.
Actors ignore SIGINT: Ctrl-C reaches the learner, which stops them; an actor whose learner is gone
(killed) stops on its own at its next chunk. The learner shares the number of rows it has taken; an actor more
than ``MAX_CHUNKS_AHEAD`` chunks ahead of it waits, so a faster actor's steps cannot pile up in the learner.
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import queue
import signal
import time
from typing import Any

import numpy as np

from sb3_rd2.common.actors.protocol import ActorSpec, process_exists, run_actor, too_far_ahead

#: chunks each actor may have in flight before a put blocks
QUEUE_CHUNKS_PER_ACTOR = 8
#: seconds an actor waits at a full queue before it looks at the stop flag again
_PUT_POLL_S = 0.1
#: seconds between an actor's looks at the learner's rows while it is too far ahead of the slowest actor
_AHEAD_POLL_S = 0.005


class LocalChannel:
    """The actor's end: the step queue, the error queue, the shared weights and their version, the stop flag, and
    the rows the learner has taken (the actor's back-pressure)."""

    def __init__(self, data: Any, errors: Any, weights: Any, version: Any, stop: Any, rows: Any) -> None:
        self.data, self.errors, self.weights, self.version, self.stop = data, errors, weights, version, stop
        self.rows = rows
        self.learner_pid: int | None = None  # set in the actor's process: a learner killed can set no stop flag
        self.sent_steps = 0  # in the actor's process: the steps it has sent

    def _learner_waits(self) -> bool:
        # the actor loop looks for its learner after each chunk; one waiting here must look while it waits
        return not self.stop.is_set() and (self.learner_pid is None or process_exists(self.learner_pid))

    def put(self, message: dict[str, Any]) -> None:
        if message["kind"] == "error":
            self.errors.put(message)  # synchronous: it is in the pipe before the process exits
            return
        steps = len(message["versions"])
        self.sent_steps += steps
        while too_far_ahead(self.sent_steps, self.rows.value, steps) and self._learner_waits():
            time.sleep(_AHEAD_POLL_S)
        while self._learner_waits():
            try:
                self.data.put(message, timeout=_PUT_POLL_S)
                return
            except queue.Full:
                continue

    def stopped(self) -> bool:
        return self.stop.is_set()

    def newer_weights(self, version: int) -> tuple[int, np.ndarray] | None:
        if self.version.value == version:  # no lock: a stale read only delays the update by one chunk
            return None
        with self.weights.get_lock():
            return int(self.version.value), np.frombuffer(self.weights.get_obj(), dtype=np.float32).copy()


def _process_main(spec: ActorSpec, channel: LocalChannel) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the learner handles Ctrl-C and stops the actors
    channel.data.cancel_join_thread()  # exit without waiting for the learner to read what is left
    channel.learner_pid = spec.parent_pid
    run_actor(spec, channel)


class ProcessActorPool:
    """Starts one process per actor spec and gives the learner their messages.

    :param specs: one spec per actor
    :param n_parameters: size of the flat weight vector
    :param start_method: ``multiprocessing`` start method (``"forkserver"``, or ``"spawn"``)
    """

    backend = "process"

    def __init__(self, specs: list[ActorSpec], n_parameters: int, start_method: str = "forkserver") -> None:
        self._ctx: Any = mp.get_context(start_method)
        if start_method == "forkserver":
            self._ctx.set_forkserver_preload(["sb3_rd2.common.actors.protocol"])
        self.specs = specs
        self._data = self._ctx.Queue(maxsize=QUEUE_CHUNKS_PER_ACTOR * len(specs))
        self._weights = self._ctx.Array(ctypes.c_float, n_parameters, lock=True)
        self._version = self._ctx.Value(ctypes.c_long, specs[0].version if specs else 0, lock=False)
        self._errors = self._ctx.SimpleQueue()
        self._stop = self._ctx.Event()
        self._rows = self._ctx.Value(ctypes.c_long, 0, lock=False)
        self._channel = LocalChannel(self._data, self._errors, self._weights, self._version, self._stop, self._rows)
        self.processes: list[Any] = []

    def start(self) -> None:
        for spec in self.specs:
            process = self._ctx.Process(
                target=_process_main, args=(spec, self._channel), name=f"rd2-actor-{spec.index}", daemon=True
            )
            process.start()
            self.processes.append(process)

    def publish(self, version: int, flat: np.ndarray) -> None:
        """Make ``flat`` the weights of ``version`` for every actor."""
        with self._weights.get_lock():
            np.frombuffer(self._weights.get_obj(), dtype=np.float32)[:] = flat  # type: ignore[call-overload]
            self._version.value = version  # type: ignore[assignment]

    def acknowledge(self, rows: int) -> None:
        """Tell the actors that the learner has taken ``rows`` rows (one step of each actor per row)."""
        self._rows.value = rows  # type: ignore[assignment]

    def receive(self, timeout: float, max_messages: int = 64) -> list[dict[str, Any]]:
        """Messages waiting now, or the first to arrive within ``timeout`` seconds (possibly none).

        An actor's error message, when there is one, comes first.
        """
        messages = []
        if not self._errors.empty():
            return [self._errors.get()]
        try:
            messages.append(self._data.get(timeout=timeout) if timeout > 0 else self._data.get_nowait())
            while len(messages) < max_messages:
                messages.append(self._data.get_nowait())
        except queue.Empty:
            pass
        return messages

    def dead_actor(self) -> str | None:
        """A description of the first actor process that has exited, or ``None`` while all run."""
        for spec, process in zip(self.specs, self.processes, strict=True):
            code = process.exitcode
            if code is None:
                continue
            how = f"was killed by {signal.Signals(-code).name}" if code < 0 else f"exited with code {code}"
            return f"actor {spec.index} (process {process.pid}) {how}"
        return None

    def close(self) -> None:
        """Stop every actor and wait for it; terminate, then kill, those that do not stop in time."""
        self._stop.set()
        for process in self.processes:
            process.join(timeout=5.0)
        for process in self.processes:
            if process.is_alive():
                process.terminate()
                process.join(timeout=2.0)
            if process.is_alive():
                process.kill()
                process.join()
        self._data.close()
        self._data.cancel_join_thread()
        self._errors.close()
