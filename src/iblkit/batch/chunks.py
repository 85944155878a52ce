"""GPU textures on the Ray executor: which textures go to the GPU actors, how the driver cuts
them into chunks, and what an actor does with a chunk.

A texture task of its own, on a GPU block encoder, would open a device in whatever worker it
lands in and submit alone. Instead the driver sends such textures to the actor pool several
per call, and each actor process keeps one :class:`~iblkit.codecs.gpu_batch.GpuBatcher`
(made on its first chunk, kept for its life) that a chunk's items share while they run on a
few threads, as the local executor's textures do: several textures per submission, the same
bytes as one each (docs/textures.md, *GPU batches*).

No Ray here: the driver (:mod:`~iblkit.batch.ray_exec`) calls these, and so can the tests.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from iblkit.batch.work import Task, run_task, textures_on_gpu
from iblkit.codecs.gpu_batch import GpuBatcher
from iblkit.texture.options import TextureOptions

#: At most this many textures per actor call: enough for the actor's threads to keep its
#: batcher's submissions full, few enough that an actor's death re-runs little.
CHUNK_ITEMS = 8
#: At most this many input bytes per chunk (one item may exceed it alone). The driver holds a
#: chunk's inputs in the object store until it returns (and, without a shared output folder,
#: its outputs come back in one result of about the same size), so this bounds both per actor;
#: it also keeps a chunk's run time (what a death re-runs, what its deadline covers) near
#: eight 2048² textures (≈ 8 MB of PNG each, docs/scaling.md): two 4096² ones fill it.
CHUNK_BYTES = 64 << 20
#: Textures in flight inside an actor: each holds its decoded image and mips (within
#: ``io.memory.TEXTURES``), and these threads overlap the CPU stages with the GPU. Fewer than
#: the local default (``texture.batch.default_jobs``): an actor's CPUs are the Ray node's
#: share, not a whole host.
CHUNK_THREADS = 4


def textures_on_actors(options: TextureOptions, cluster_gpus: float) -> bool:
    """Whether a batch's textures go to the GPU actors (else CPU tasks), decided on the
    driver: ``--encoder gpu`` always; ``auto`` when the cluster has GPUs and the preset has a
    GPU form (``auto`` takes the GPU encoders only on a real GPU, which the actors hold);
    ``cpu`` never."""
    from iblkit.texture.encoders import GPU_PRESETS

    if options.encoder == "gpu":
        return True
    return options.encoder == "auto" and cluster_gpus > 0 and options.preset in GPU_PRESETS


def take_chunk(queue: deque[int], size_of: Callable[[int], int], actors: int) -> list[int]:
    """Pop the next chunk of ``queue`` (item indices, oldest first): at most
    :data:`CHUNK_ITEMS` and :data:`CHUNK_BYTES` of ``size_of`` (at least one item), and at
    most an even share of what is still queued over the ``actors`` (guided scheduling: the
    chunks shrink as the queue drains, so a short queue still spreads over the whole pool
    and the actors finish close together)."""
    share = math.ceil(len(queue) / max(1, actors))
    limit = max(1, min(CHUNK_ITEMS, share))
    chunk: list[int] = []
    total = 0
    while queue and len(chunk) < limit:
        size = max(0, size_of(queue[0]))
        if chunk and total + size > CHUNK_BYTES:
            break
        chunk.append(queue.popleft())
        total += size
    return chunk


def chunk_deadline(items: int, item_timeout: float) -> float:
    """Seconds a chunk of ``items`` may take: ``item_timeout`` for each round of its items
    through the actor's :data:`CHUNK_THREADS` threads."""
    return item_timeout * math.ceil(max(1, items) / CHUNK_THREADS)


class ChunkRunner:
    """An actor's side of the chunks: one batcher for the process's life, made on the first
    chunk whose encoder resolves to this process's GPU (every chunk of a batch has the same
    options); none on the CPU encoders. ``make_batcher``: how it is made (tests pass one
    with a hook)."""

    def __init__(self, make_batcher: Callable[[], GpuBatcher] = GpuBatcher) -> None:
        self._make_batcher = make_batcher
        self._batcher: GpuBatcher | None = None
        self._resolved = False

    def run(self, tasks: Sequence[Task], fetchers: Sequence[Callable[[], bytes] | None]
            ) -> dict[str, Any]:
        """Run a chunk's items on up to :data:`CHUNK_THREADS` threads sharing the batcher:
        ``{"results": [run_task's result per task], "gpu_submissions": n or None}``, ``n``
        the submissions the batcher made for this chunk (None without a batcher)."""
        if not self._resolved and tasks:
            self._resolved = True
            if textures_on_gpu(tasks[0].texture_options):
                self._batcher = self._make_batcher()  # open for the process's life
        batcher = self._batcher
        before = len(batcher.submissions) if batcher is not None else 0
        with ThreadPoolExecutor(max_workers=max(1, min(len(tasks), CHUNK_THREADS)),
                                thread_name_prefix="iblkit-chunk") as pool:
            results = list(pool.map(lambda tf: run_task(tf[0], tf[1], batcher=batcher),
                                    zip(tasks, fetchers, strict=True)))
        # the batcher counts a submission before its blocks go back, and one chunk runs at a
        # time (the actor takes one call at once): the difference is this chunk's alone
        used = len(batcher.submissions) - before if batcher is not None else None
        return {"results": results, "gpu_submissions": used}
