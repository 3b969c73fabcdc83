"""sosbox map's options: the default model is the model registry's first."""

from __future__ import annotations

import pytest

from sosbox.errors import ConfigError
from sosbox_range.cli import map_config
from sosbox_range.cli.map_config import ModelFlags, resolve
from sosbox_range.models.range_models import ModelKind, ScaledRange
from sosbox_range.models.registry import MODELS


def test_without_model_the_registry_first_model_is_searched() -> None:
    first = next(iter(MODELS.values()))
    assert type(resolve({}).options.model) in first.classes
    assert type(resolve({}, error_bound=2.0).options.model) in first.classes


def test_the_default_follows_the_registry(monkeypatch: pytest.MonkeyPatch) -> None:
    scale = MODELS["scale"]
    reordered = {"scale": scale, **{k: v for k, v in MODELS.items() if k != "scale"}}
    monkeypatch.setattr(map_config, "MODELS", reordered)
    monkeypatch.setattr(map_config, "DEFAULT_MODEL", next(iter(reordered)))
    assert isinstance(resolve({}, error_bound=1.0).options.model, ScaledRange)


def test_an_unknown_model_lists_the_registry() -> None:
    with pytest.raises(ConfigError, match=f"choose from {', '.join(MODELS)}"):
        resolve({}, model=ModelFlags(model="nosuch"))
    assert all(isinstance(m, ModelKind) for m in MODELS.values())
