"""``sosbox locate -o FILE.jsonl --resume``: a resumed run writes what an uninterrupted one does.

A run is stopped after a few epochs' searches (Ctrl-C inside the search, as
a kill would stop it: the file then holds the header and the own lines
streamed so far); the same command with ``--resume`` must search only the
other epochs and end with the file an uninterrupted run writes, CPU times
aside.  The searches are counted through the function ``locate`` calls.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from locate_run import Files, run, without_cpu, write_files

import sosbox_range.localization.locate as locate_module
from sosbox_range.output.locate_document import OWN_KEYS

Searched = list[float]


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> Files:
    return write_files(tmp_path_factory.mktemp("locate-resume"))


@pytest.fixture(scope="module")
def whole(files: Files) -> list[dict[str, Any]]:
    """The lines of the uninterrupted run."""
    out = files.ranges.parent / "whole.jsonl"
    run(files.argv(out))
    return _lines(out)


def _lines(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines()]


@pytest.fixture
def searched(monkeypatch: pytest.MonkeyPatch) -> Callable[[int | None], Searched]:
    """Count the epochs' searches (their times); stop the run (Ctrl-C) before search ``stop``."""
    real = locate_module.search_epoch

    def arm(stop: int | None = None) -> Searched:
        times: Searched = []

        def counting(epoch: Any, *args: Any) -> Any:
            if stop is not None and len(times) == stop:
                raise KeyboardInterrupt
            times.append(epoch.t)
            return real(epoch, *args)

        monkeypatch.setattr(locate_module, "search_epoch", counting)
        return times

    return arm


def _stopped(files: Files, out: Path, arm: Callable[[int | None], Searched], n: int) -> None:
    arm(n)
    run(files.argv(out), status=130)  # "sosbox: interrupted"


def test_a_stopped_run_keeps_its_header_and_each_search_it_finished(
    files: Files,
    whole: list[dict[str, Any]],
    searched: Callable[[int | None], Searched],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "loc.jsonl"
    _stopped(files, out, searched, 3)
    assert capsys.readouterr().err == "sosbox: interrupted\n"
    lines = _lines(out)
    assert [line["record"] for line in lines] == ["header", "own", "own", "own"]
    assert lines[0]["fingerprint"] == whole[0]["fingerprint"]
    assert lines[0]["settings"] == {"error_bound": 0.2}
    for own, epoch in zip(lines[1:], whole[1:4], strict=True):  # the JSON's own members
        assert without_cpu(own) == {"record": "own", **without_cpu({k: epoch[k] for k in OWN_KEYS})}


def test_the_resumed_run_searches_the_rest_and_ends_as_the_whole_run(
    files: Files,
    whole: list[dict[str, Any]],
    searched: Callable[[int | None], Searched],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "loc.jsonl"
    _stopped(files, out, searched, 3)
    stopped = _lines(out)
    capsys.readouterr()
    times = searched(None)
    run(files.argv(out, "--resume"))
    assert capsys.readouterr().err == ""
    assert times == [e["t"] for e in whole[4:-1]]  # the epochs after the third
    resumed = _lines(out)
    assert without_cpu(resumed) == without_cpu(whole)
    # the first three epochs are those of the stopped run, CPU times included
    assert [e["cpu"] for e in resumed[1:4]] == [e["cpu"] for e in stopped[1:]]


def test_a_truncated_last_line_is_dropped_and_its_epoch_searched_again(
    files: Files,
    whole: list[dict[str, Any]],
    searched: Callable[[int | None], Searched],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "loc.jsonl"
    _stopped(files, out, searched, 3)
    data = out.read_bytes()
    out.write_bytes(data[: data.rstrip(b"\n").rfind(b"\n") + 40])  # the third line cut short
    capsys.readouterr()
    times = searched(None)
    run(files.argv(out, "--resume"))
    err = capsys.readouterr().err
    assert err.startswith("sosbox: warning: --resume: ") and "cut short" in err
    assert len(err.splitlines()) == 1
    assert times[0] == whole[3]["t"]  # the third epoch, searched again
    assert without_cpu(_lines(out)) == without_cpu(whole)


def test_resuming_a_finished_file_searches_nothing_and_may_add_the_truth(
    files: Files,
    whole: list[dict[str, Any]],
    searched: Callable[[int | None], Searched],
    tmp_path: Path,
) -> None:
    out = tmp_path / "loc.jsonl"
    run(files.argv(out, truth=False))
    assert "evaluation" not in _lines(out)[-1]
    times = searched(None)
    run(files.argv(out, "--resume"))  # now with --truth: only scored
    assert times == []
    assert without_cpu(_lines(out)) == without_cpu(whole)


def _map_jsonl(path: Path) -> None:
    path.write_text('{"id": "A", "method": "sosbox", "box": null}\n')


REFUSED = {
    "another band": (["--error-bound", "0.3"], "--error-bound 0.2, this run has 0.3"),
    "another window": (["--window", "0.6"], "--window 0.5, this run has 0.6"),
    "other ranges": (["RANGES2"], "from other ranges (RANGES)"),
    "a map file": (["MAPFILE"], "is not a `sosbox locate --format jsonl` file"),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_a_file_of_another_run_is_refused_and_left_alone(
    case: str,
    files: Files,
    tmp_path: Path,
    searched: Callable[[int | None], Searched],
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "loc.jsonl"
    _stopped(files, out, searched, 2)
    extra, needle = REFUSED[case]
    argv = files.argv(out, "--resume")
    if extra == ["RANGES2"]:
        other = tmp_path / "ranges.csv"
        text = files.ranges.read_text().splitlines()
        other.write_text("\n".join(text[:-1]) + "\n")  # one range fewer
        argv[1], extra = str(other), []
    if extra == ["MAPFILE"]:
        _map_jsonl(out)
        extra = []
    before = out.read_bytes()
    capsys.readouterr()
    times = searched(None)
    run([*argv, *extra], status=2)
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("sosbox: error: --resume: "), lines
    assert needle in lines[0]
    assert out.read_bytes() == before and times == []


def test_a_band_chosen_from_the_data_is_not_chosen_again(
    files: Files, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--error-bound auto``: the stopped run's header holds the chosen band, which the
    resumed run takes; its epochs are those of a run given that band."""
    import sosbox_range.localization.band as band_module

    real_choose, real_search = band_module.choose_band, locate_module.search_epoch
    chosen: list[Any] = []
    searches: Searched = []
    stop: list[int | None] = [2]

    def choose(*args: Any) -> Any:
        chosen.append(real_choose(*args))
        return chosen[-1]

    def search(epoch: Any, *args: Any) -> Any:
        if chosen and stop[0] is not None and len(searches) == stop[0]:
            raise KeyboardInterrupt
        if chosen:  # the run's own searches, not those of the band's first runs
            searches.append(epoch.t)
        return real_search(epoch, *args)

    monkeypatch.setattr(band_module, "choose_band", choose)
    monkeypatch.setattr(locate_module, "search_epoch", search)
    out, given = tmp_path / "loc.jsonl", tmp_path / "given.jsonl"
    argv = files.argv(out, "--error-bound", "auto", "--min-size", "4")
    run(argv, status=130)
    (band,) = chosen
    expected = {"error_bound": band.value, "chosen": {"error_bound": band.to_dict()}}
    assert _lines(out)[0]["settings"] == expected
    stop[0] = None
    run([*argv, "--resume"])
    assert len(chosen) == 1 and len(searches) == 7  # 2 before the stop, the other 5 after
    lines = _lines(out)
    assert {k: lines[0]["settings"][k] for k in expected} == expected
    run(files.argv(given, "--error-bound", repr(band.value), "--min-size", "4"))
    assert without_cpu(lines[1:]) == without_cpu(_lines(given)[1:])


def test_a_run_refused_before_any_search_leaves_an_existing_file_alone(
    files: Files, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Without --resume a JSON Lines file is replaced, but only from the first search on."""
    out = tmp_path / "loc.jsonl"
    out.write_text("an older result\n")
    strangers = tmp_path / "beacons.csv"
    strangers.write_text("beacon_id,x,y\nX,0,0\nY,5,0\nZ,0,5\n")  # no range to them
    argv = files.argv(out)
    argv[argv.index("--beacons") + 1] = str(strangers)
    run(argv, status=2)
    assert "no range is to a beacon of --beacons" in capsys.readouterr().err
    assert out.read_text() == "an older result\n"
