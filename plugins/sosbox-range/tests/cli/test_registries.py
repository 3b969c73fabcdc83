"""The tables ``sosbox map`` reads its choices from: formats, models, executors, estimators.

A new entry is one record in its table: the command's choices, its help and
its checks follow without another edit (the built-ins go through the same
tables).
"""

from __future__ import annotations

import argparse
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import pytest

from sosbox.plugin_api import ConfigError
from sosbox_range.cli.map_command import configure
from sosbox_range.estimators.registry import ESTIMATORS
from sosbox_range.models.registry import MODEL_CLASSES, MODELS
from sosbox_range.output import formats
from sosbox_range.output.format_record import OutputFormat
from sosbox_range.parallel import executors
from sosbox_range.parallel.executors import ExecutorKind, StartedExecutor


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sosbox map")
    configure(p)
    return p


def _action(parser: argparse.ArgumentParser, flag: str) -> argparse.Action:
    (action,) = (a for a in parser._actions if flag in a.option_strings)
    return action


def _tsv(doc: dict[str, Any], crs: str | None) -> bytes:
    return b"".join(f"{b['id']}\t{b['status']}\n".encode() for b in doc["beacons"])


TSV = OutputFormat("tsv", (".tsv", ".tab"), _tsv)


def test_the_defaults_come_first() -> None:
    assert next(iter(formats.FORMATS)) == formats.DEFAULT == "json"
    assert next(iter(MODELS)) == "scale"
    assert next(iter(executors.EXECUTORS)) == "process"


def test_the_choices_are_the_tables() -> None:
    parser = _parser()
    assert _action(parser, "--format").choices == tuple(formats.FORMATS)
    assert _action(parser, "--model").choices == tuple(MODELS)
    assert _action(parser, "--executor").choices == tuple(executors.EXECUTORS)
    assert all(name in (_action(parser, "--method").help or "") for name in ESTIMATORS)


def test_the_model_classes_are_the_records_classes_once_each() -> None:
    classes = [c for m in MODELS.values() for c in m.classes]
    assert list(MODEL_CLASSES) == classes and len(set(classes)) == len(classes)


def test_a_new_format_is_one_record(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(formats.FORMATS, "tsv", TSV)
    parser = _parser()
    assert "tsv" in (_action(parser, "--format").choices or ())
    assert ".tsv" in (_action(parser, "--format").help or "")
    assert formats.choose_format(None, "out/MAP.TAB") == "tsv"
    with pytest.raises(ConfigError, match=r"names a tsv file; use a \.json name"):
        formats.choose_format("json", "out/map.tsv")
    doc = {"beacons": [{"id": "7", "status": "resolved"}]}
    assert formats.render(doc, "tsv") == b"7\tresolved\n"
    with pytest.raises(ConfigError, match="--crs applies to --format geojson only"):
        formats.check_crs("EPSG:32633", "tsv")


def test_the_leaves_rule_reads_the_records(monkeypatch: pytest.MonkeyPatch) -> None:
    from sosbox_range.output.plan import OutputPlan

    monkeypatch.setitem(formats.FORMATS, "tsv", TSV)
    args = _parser().parse_args(["r.csv", "-o", "m.tsv", "--leaves"])
    with pytest.raises(ConfigError, match="written in json and jsonl only, not tsv"):
        OutputPlan.from_args(args)
    leafy = OutputFormat("tsv", (".tsv",), _tsv, leaves=True)
    monkeypatch.setitem(formats.FORMATS, "tsv", leafy)
    assert OutputPlan.from_args(args).leaves


def test_an_unknown_format_is_refused() -> None:
    with pytest.raises(ConfigError, match="unknown output format 'xml'; choose from json, jsonl"):
        formats.render({"beacons": []}, "xml")


def test_a_new_executor_is_one_record(monkeypatch: pytest.MonkeyPatch) -> None:
    def start(workers: int | None, scheduler: str | None, timeout: float) -> StartedExecutor:
        pool = ThreadPoolExecutor(workers or 1)
        return StartedExecutor(pool, pool.shutdown, workers or 1)

    kind = ExecutorKind("thread", "threads of this process", start)
    monkeypatch.setitem(executors.EXECUTORS, "thread", kind)
    assert "or thread: threads of this process" in executors.executor_help()
    assert "thread" in (_action(_parser(), "--executor").choices or ())
    with executors.open_executor("thread", workers=2) as pool:
        assert pool is not None and pool.submit(sum, (1, 2)).result() == 3
    with pytest.raises(ConfigError, match="needs --executor dask"):
        executors.check_executor("thread", "tcp://host:8786")
