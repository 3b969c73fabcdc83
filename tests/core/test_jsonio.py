"""``sosbox.jsonio``: numpy in, standard JSON out, non-finite numbers refused."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pytest

from sosbox.cli import files
from sosbox.errors import DataError
from sosbox.jsonio import NonFiniteError, dumps, json_bytes, to_jsonable


@dataclass(frozen=True)
class Point:
    name: str
    xy: tuple[float, float]


def test_numpy_scalars_and_arrays_become_python_types() -> None:
    value = {
        "f": np.float64(1.5),
        "f32": np.float32(0.25),
        "i": np.int64(7),
        "b": np.bool_(True),
        "a": np.array([[1.0, 2.0], [3.0, 4.0]]),
        "ints": np.arange(3, dtype=np.int8),
    }
    out = to_jsonable(value)
    assert out == {"f": 1.5, "f32": 0.25, "i": 7, "b": True, "a": [[1.0, 2.0], [3.0, 4.0]],
                   "ints": [0, 1, 2]}  # fmt: skip
    assert type(out["f"]) is float and type(out["i"]) is int and type(out["b"]) is bool
    assert type(out["ints"][0]) is int


def test_tuples_keys_and_dataclasses() -> None:
    out = to_jsonable({1: (1, 2), "p": Point("a", (np.float64(0.5), 2.0)), "s": {"b", "a"}})
    assert out == {"1": [1, 2], "p": {"name": "a", "xy": [0.5, 2.0]}, "s": ["a", "b"]}


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -np.inf, np.float32("nan")])
def test_non_finite_numbers_are_refused_with_their_place(bad: float) -> None:
    doc = {"leaves": [{"lo": [0.0, 1.0]}, {"lo": np.array([2.0, bad])}]}
    with pytest.raises(NonFiniteError, match=r"leaves\[1\]\.lo\[1\] is") as info:
        to_jsonable(doc)
    assert info.value.where == "leaves[1].lo[1]"
    with pytest.raises(NonFiniteError):
        dumps(doc)


def test_other_types_are_a_type_error() -> None:
    with pytest.raises(TypeError, match=r"x\[0\]: object is not JSON serialisable"):
        to_jsonable({"x": [object()]})


def test_dumps_is_standard_json_that_round_trips() -> None:
    doc = {"lo": np.array([-1.0, 2.5]), "n": np.int32(3), "none": None, "t": ("a", 1)}
    text = dumps(doc)
    assert json.loads(text) == {"lo": [-1.0, 2.5], "n": 3, "none": None, "t": ["a", 1]}
    assert text == json.dumps(json.loads(text), indent=2)
    assert dumps([1], indent=None) == "[1]"


def test_json_bytes_names_the_flag_and_the_place_on_overflow() -> None:
    assert json_bytes({"a": np.float64(1.0)}, "-o") == b'{\n  "a": 1.0\n}\n'
    with pytest.raises(DataError, match=r"^-o: the result holds a non-finite number \(best\.size"):
        json_bytes({"best": {"size": np.float64(np.inf)}}, "-o")


def test_the_file_helpers_use_the_same_encoder() -> None:
    assert files.json_bytes is json_bytes
