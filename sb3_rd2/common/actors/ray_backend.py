"""Actors as Ray actors, on every machine of a Ray cluster; the learner stays in the driver process.

The actor loop is :func:`~sb3_rd2.common.actors.protocol.run_actor`, as for local processes; only the channel
differs. Chunks go through a :class:`ray.util.queue.Queue` (bounded: a learner far behind slows the actors
down instead of filling memory); the weights live in a small Ray actor, :class:`WeightStore`, that each actor
asks for a newer version once per chunk, which also carries the stop flag. Ray moves the bytes between
machines, so nothing here opens a socket.

``learn`` connects to the Ray instance the script has started or joined (``ray.init(address="auto")`` on a
cluster made with ``ray start``), or starts a local one. Each actor asks Ray for one CPU; the package must be
installed on every machine (the actors import it to rebuild the envs).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import ray
from ray.util.queue import Empty, Full, Queue

from sb3_rd2.common.actors.protocol import ActorSpec, run_actor, too_far_ahead

#: chunks each actor may have in the queue before a put blocks
QUEUE_CHUNKS_PER_ACTOR = 8
#: seconds an actor waits at a full queue before it asks whether to stop
_PUT_POLL_S = 0.5
#: seconds between an actor's questions for the learner's rows while it is too far ahead of the slowest actor
_AHEAD_POLL_S = 0.02


@ray.remote(num_cpus=0)
class WeightStore:
    """The latest published weights, the rows the learner has taken, and whether the actors must stop."""

    def __init__(self, version: int) -> None:
        self.version, self.stop_requested, self.rows = version, False, 0
        self.flat: np.ndarray | None = None

    def acknowledge(self, rows: int) -> None:
        self.rows = rows

    def progress(self) -> tuple[bool, int]:
        return self.stop_requested, self.rows

    def publish(self, version: int, flat: np.ndarray) -> None:
        self.version, self.flat = version, flat

    def stop(self) -> None:
        self.stop_requested = True

    def stopped(self) -> bool:
        return self.stop_requested

    def poll(self, version: int) -> tuple[bool, int, np.ndarray | None]:
        newer = self.flat if self.version != version else None
        return self.stop_requested, self.version, newer


class RayChannel:
    """The actor's end: the shared queue and the weight store (the stop flag is refreshed once per chunk)."""

    def __init__(self, data: Queue, store: Any) -> None:
        self.data, self.store, self._stopped = data, store, False
        self.sent_steps, self._rows = 0, 0  # in the actor: the steps it has sent, the learner's rows last heard

    def put(self, message: dict[str, Any]) -> None:
        if message["kind"] != "error":
            steps = len(message["versions"])
            self.sent_steps += steps
            while not self._stopped and too_far_ahead(self.sent_steps, self._rows, steps):
                self._stopped, self._rows = ray.get(self.store.progress.remote())
                if too_far_ahead(self.sent_steps, self._rows, steps):
                    time.sleep(_AHEAD_POLL_S)
        while not self._stopped:
            try:
                self.data.put(message, timeout=_PUT_POLL_S)
                return
            except Full:
                self._stopped = ray.get(self.store.stopped.remote())

    def newer_weights(self, version: int) -> tuple[int, np.ndarray] | None:
        self._stopped, latest, flat = ray.get(self.store.poll.remote(version))
        return None if flat is None else (latest, flat)

    def stopped(self) -> bool:
        return self._stopped


#: seconds the actors may take to be placed on the cluster (an autoscaler may be adding a machine)
ACTOR_START_TIMEOUT_S = 120.0


@ray.remote(num_cpus=1)
class RayActor:
    """One actor: runs the actor loop until the learner stops it."""

    def run(self, spec: ActorSpec, channel: RayChannel) -> None:
        run_actor(spec, channel)


class RayActorPool:
    """Starts one Ray actor per spec and gives the learner their messages (same interface as the local pool).

    :param specs: one spec per actor
    :param n_parameters: size of the flat weight vector (unused: Ray sizes the objects itself)
    """

    backend = "ray"

    def __init__(self, specs: list[ActorSpec], n_parameters: int) -> None:
        if not ray.is_initialized():
            ray.init()
        self.specs = specs
        self._data = Queue(maxsize=QUEUE_CHUNKS_PER_ACTOR * len(specs), actor_options={"num_cpus": 0})
        self._store = WeightStore.remote(specs[0].version if specs else 0)  # type: ignore[attr-defined]
        self.actors: list[Any] = []
        self._runs: list[Any] = []

    def start(self) -> None:
        """Place the actors and start them; an actor the cluster cannot place within
        :data:`ACTOR_START_TIMEOUT_S` is an error (the run would wait for it forever: rows need every actor)."""
        channel = RayChannel(self._data, self._store)
        self.actors = [RayActor.remote() for _ in self.specs]  # type: ignore[attr-defined]
        _, waiting = ray.wait(
            [actor.__ray_ready__.remote() for actor in self.actors], num_returns=len(self.actors),
            timeout=ACTOR_START_TIMEOUT_S,
        )  # fmt: skip
        if waiting:
            cpus = ray.cluster_resources().get("CPU", 0)
            late = f"{len(waiting)} of n_actors={len(self.specs)} Ray actors did not start within {ACTOR_START_TIMEOUT_S:g} s"
            if cpus < len(self.specs):
                raise ValueError(f"{late} (each takes one CPU; the cluster has {cpus:g}): use fewer actors or add machines")
            # the cluster has the CPUs: its workers were too slow to start (an overloaded machine)
            raise ValueError(f"{late}, though the cluster has the {cpus:g} CPUs they need: its machines are overloaded")
        self._runs = [actor.run.remote(spec, channel) for actor, spec in zip(self.actors, self.specs, strict=True)]

    def publish(self, version: int, flat: np.ndarray) -> None:
        self._store.publish.remote(version, flat)

    def acknowledge(self, rows: int) -> None:
        """Tell the actors that the learner has taken ``rows`` rows (one step of each actor per row)."""
        self._store.acknowledge.remote(rows)

    def receive(self, timeout: float, max_messages: int = 64) -> list[dict[str, Any]]:
        try:
            first = self._data.get(block=timeout > 0, timeout=timeout if timeout > 0 else None)
        except Empty:
            return []
        waiting = min(self._data.qsize(), max_messages - 1)
        return [first, *(self._data.get_nowait_batch(waiting) if waiting > 0 else [])]

    def dead_actor(self) -> str | None:
        ready, _ = ray.wait(self._runs, num_returns=len(self._runs), timeout=0)
        for ref in ready:
            index = self._runs.index(ref)
            try:
                ray.get(ref)
            except ray.exceptions.RayActorError as error:
                return f"actor {index} (Ray actor) died ({type(error).__name__}: {error})"
            except ray.exceptions.RayTaskError as error:
                return f"actor {index} (Ray actor) raised {error}"
            return f"actor {index} (Ray actor) returned before it was stopped"
        return None

    def close(self) -> None:
        """Ask the actors to stop, give them a few seconds, then kill them and the queue.

        A store too busy to answer within the few seconds (a loaded machine) is killed like the actors: closing
        runs while an error is being raised, and a timeout here would replace that error.
        """
        try:
            ray.get(self._store.stop.remote(), timeout=5)
            if self._runs:  # none when the actors could not all be placed
                ray.wait(self._runs, num_returns=len(self._runs), timeout=5.0)
        except ray.exceptions.GetTimeoutError:
            pass
        finally:
            for actor in self.actors:
                ray.kill(actor)
            ray.kill(self._store)
            self._data.shutdown()
