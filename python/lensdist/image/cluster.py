"""Image batches on a Dask cluster: one task per image (``client.map`` of
:func:`~lensdist.image._task.process_image`), results gathered as they complete.

The only module that imports Dask, and only when a batch is given ``client=`` (or the
command line ``--scheduler``). The workers read and write the images themselves, so the
input and output paths must mean the same files on every worker (a shared file system);
the batch passes absolute paths. A task that the cluster loses (a worker that dies, a
cancelled future) is a failed image like any other, and a rerun resumes the batch.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from ._task import ImageOutcome, ImageTask, one_line, process_image

INSTALL_HINT = "pip install 'lensdist[dask]'"


def _distributed() -> Any:
    try:
        import distributed
    except ImportError as e:
        raise ImportError(
            f"image batches on a cluster need dask.distributed ({INSTALL_HINT}): {e}"
        ) from None
    return distributed


def connect(address: str) -> Any:
    """A ``dask.distributed.Client`` of the scheduler at ``address`` (e.g.
    ``tcp://host:8786``); an error names the address."""
    distributed = _distributed()
    try:
        return distributed.Client(address)
    except (OSError, TimeoutError, ValueError) as e:
        raise OSError(f"cannot reach the Dask scheduler at {address}: {e}") from None


def run_on_client(
    client: Any,
    tasks: Sequence[ImageTask],
    done: Callable[[int, ImageOutcome], None],
) -> None:
    """Runs each task as one Dask task on ``client`` and calls ``done(index, outcome)``
    as each completes. An interrupt cancels what has not run."""
    distributed = _distributed()
    if not tasks:
        return
    # pure=False: two runs of one batch (a resume) are new tasks, not cached results.
    futures = client.map(process_image, list(tasks), pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    try:
        for fut in distributed.as_completed(futures):
            i = index[fut.key]
            try:
                outcome = fut.result()
            except Exception as e:
                t = tasks[i]
                outcome = ImageOutcome(
                    t.source, t.output, "failed", one_line(e, t.source) + " (on the cluster)"
                )
            finally:
                fut.release()
            done(i, outcome)
    except BaseException:
        client.cancel(futures)
        raise


__all__ = ["INSTALL_HINT", "connect", "run_on_client"]
