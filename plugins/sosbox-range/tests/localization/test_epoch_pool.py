"""The epochs' searches in chunks: the same boxes here, in worker processes and on any executor."""

from __future__ import annotations

from concurrent.futures import BrokenExecutor, Executor, Future, ThreadPoolExecutor
from functools import partial
from typing import Any

import numpy as np
import pytest
from locate_sets import BEACONS, range_log, walk

from sosbox.plugin_api import Settings
from sosbox_range.localization.anchors import anchors_from_points
from sosbox_range.localization.epoch_pool import chunks_of, search_epochs
from sosbox_range.localization.epoch_search import search_epoch
from sosbox_range.localization.epochs import Epoch, epoch_times, epochs_of
from sosbox_range.localization.motion import SpeedBound
from sosbox_range.models.range_models import BoundedError


@pytest.fixture(scope="module")
def epochs() -> list[Epoch]:
    rng = np.random.default_rng(5)
    times, positions = walk(rng, 25, 0.5, speed=1.0, start=(-3.0, 2.0))
    t, ids, r = range_log(rng, times, positions, 0.2)
    at = epoch_times(t, 1.0)
    return epochs_of(t, ids, r, anchors_from_points(BEACONS), SpeedBound(1.1), 2.0, at, None)


def _one() -> Any:
    return partial(
        search_epoch, model=BoundedError(0.2), settings=Settings(min_size=0.1), auto_k=1.0
    )


def _plain(boxes: list[Any]) -> list[tuple[Any, ...]]:
    """The boxes without their CPU seconds, which differ between runs."""
    return [(b.t, b.lo, b.hi, b.n_ranges, b.tolerated, b.c_hi, b.status, b.witness) for b in boxes]


@pytest.mark.parametrize("count", [1, 2, 7, 13])
@pytest.mark.parametrize("pieces", [1, 3, 8, 20])
def test_chunks_cover_every_index_once_in_order(count: int, pieces: int) -> None:
    chunks = chunks_of(count, pieces)
    assert [k for c in chunks for k in c] == list(range(count))
    assert len(chunks) == min(pieces, count)
    sizes = [len(c) for c in chunks]
    assert max(sizes) - min(sizes) <= 1


def test_two_worker_processes_give_the_boxes_of_one(epochs: list[Epoch]) -> None:
    here = search_epochs(_one(), epochs)
    assert [b.t for b in here] == [e.t for e in epochs]
    assert any(b.lo is not None for b in here)
    assert _plain(search_epochs(_one(), epochs, jobs=2)) == _plain(here)


def test_any_executor_gives_the_boxes_of_this_process(epochs: list[Epoch]) -> None:
    here = search_epochs(_one(), epochs)
    with ThreadPoolExecutor(3) as pool:
        assert _plain(search_epochs(_one(), epochs, jobs=3, executor=pool)) == _plain(here)


class _BreaksOnSecondChunk(Executor):
    """Runs tasks at once, except that the second submitted fails as a broken executor's."""

    def __init__(self) -> None:
        self.submitted = 0

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future[Any]:
        self.submitted += 1
        future: Future[Any] = Future()
        if self.submitted == 2:
            future.set_exception(BrokenExecutor("worker gone"))
        else:
            future.set_result(fn(*args, **kwargs))
        return future


def test_a_broken_chunk_leaves_its_epochs_without_a_box_and_the_rest_as_they_are(
    epochs: list[Epoch],
) -> None:
    here = search_epochs(_one(), epochs)
    broken = search_epochs(_one(), epochs, jobs=1, executor=_BreaksOnSecondChunk())
    second = chunks_of(len(epochs), 4)[1]
    for k, (b, ref) in enumerate(zip(broken, here, strict=True)):
        if k in second:
            assert (b.status, b.lo, b.hi, b.t) == ("failed", None, None, ref.t)
        else:
            assert _plain([b]) == _plain([ref])
