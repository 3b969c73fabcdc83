"""The ``sosbox locate --plot`` figure: decoded pixels, what each panel draws, the zooms.

Most tests draw a hand-made document (no search: a path of 20 epochs with
boxes around it), whose boxes, estimates and truths are known; one runs the
command on :mod:`locate_run`'s data.
"""

from __future__ import annotations

import importlib.util
import io
import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from locate_run import Files, run, write_files

from sosbox_range.output.locate_plot import (
    ZOOM_EPOCHS,
    ZOOMS,
    render_locate_figure,
    save_locate_figure,
    zoom_groups,
)


def _doc(n: int = 20) -> dict[str, Any]:
    """A document of ``n`` epochs: a robot standing still for 6 epochs, then walking east;
    box half-sides 0.4 to 1.1 m around the truth, the estimate 0.1 m off; no box at epoch 9."""
    x = np.concatenate([np.zeros(6), np.arange(1, n - 5) * 1.5])
    epochs = []
    for k in range(n):
        truth = [float(x[k]), 2.0 + 0.1 * k]
        half = 0.4 + 0.7 * (k % 3) / 2
        box = {"lo": [truth[0] - half, truth[1] - half], "hi": [truth[0] + half, truth[1] + half]}
        epochs.append(
            {
                "t": float(k),
                "box": None if k == 9 else box,
                "area": None if k == 9 else (2 * half) ** 2,
                "estimate": None if k == 9 else [truth[0] + 0.1, truth[1]],
                "status": "too_few" if k == 9 else "ok",
                "truth": truth,
            }
        )
    return {
        "format": "sosbox-range-locate",
        "settings": {"error_bound": 0.5, "motion": "speed <= 2 m/s", "window": 3.0, "dim": 2},
        "beacons": [
            {"id": "A", "position": [-5.0, -5.0], "radius": 0.0, "box": None},
            {
                "id": "M",
                "position": [30.0, 8.0],
                "radius": 0.71,
                "box": {"lo": [29.5, 7.5], "hi": [30.5, 8.5]},
            },
        ],
        "epochs": epochs,
        "evaluation": {"epochs": n, "contained": n - 1, "contained_fraction": 0.95, "ate": 0.1},
    }


@pytest.fixture(scope="module")
def doc() -> dict[str, Any]:
    return _doc()


@pytest.fixture(scope="module")
def figure(doc: dict[str, Any]) -> Any:
    return render_locate_figure(doc)


def _axes(fig: Any, gid: str) -> Any:
    (ax,) = [a for a in fig.axes if a.get_gid() == gid]
    return ax


def _bytes(doc: dict[str, Any], fmt: str) -> bytes:
    buf = io.BytesIO()
    save_locate_figure(buf, doc, fmt=fmt)
    return buf.getvalue()


def test_the_png_decodes_to_the_figure_size_and_is_not_blank(
    doc: dict[str, Any], figure: Any
) -> None:
    from matplotlib.image import imread

    data = _bytes(doc, "png")
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    image = imread(io.BytesIO(data))
    figure.draw_without_rendering()  # the constrained layout settles when drawn
    tight = figure.get_tightbbox(figure.canvas.get_renderer())  # inches
    assert image.shape[0] == pytest.approx((tight.height + 0.24) * 110, abs=2)
    assert image.shape[1] == pytest.approx((tight.width + 0.24) * 110, abs=2)
    assert image.shape[0] > 700 and image.shape[1] > 900
    rgb = np.round(image[..., :3] * 255).astype(int).reshape(-1, 3)
    assert len(np.unique(rgb, axis=0)) > 200  # lines, fills and text, not a blank canvas


def test_the_svg_is_identical_for_identical_documents(doc: dict[str, Any]) -> None:
    svg = _bytes(doc, "svg")
    assert svg == _bytes(_doc(), "svg")
    assert b"<svg" in svg and b">Z1<" in svg  # text kept as text


def test_a_pdf_is_written_and_another_format_refused(doc: dict[str, Any]) -> None:
    assert _bytes(doc, "pdf").startswith(b"%PDF")
    with pytest.raises(ValueError, match="unknown figure format 'gif'"):
        save_locate_figure(io.BytesIO(), doc, fmt="gif")


def test_the_overview_draws_every_box_the_paths_and_the_beacons(
    doc: dict[str, Any], figure: Any
) -> None:
    ax = _axes(figure, "overview")
    (tube,) = ax.collections  # one PolyCollection for all the boxes
    boxed = [e for e in doc["epochs"] if e["box"] is not None]
    quads = [p.vertices[:4] for p in tube.get_paths()]
    assert len(quads) == len(boxed) == 19
    for quad, e in zip(quads, boxed, strict=True):
        assert np.allclose(quad.min(axis=0), e["box"]["lo"])
        assert np.allclose(quad.max(axis=0), e["box"]["hi"])
    lines = [line for line in ax.get_lines() if len(line.get_xdata()) > 2]
    (path,) = [line for line in lines if line.get_color() == "black"]
    expected = np.array([e["estimate"] or [np.nan, np.nan] for e in doc["epochs"]])
    assert np.array_equal(np.column_stack(path.get_data()), expected, equal_nan=True)
    markers = [line for line in ax.get_lines() if line.get_marker() == "^"]
    assert sorted((float(m.get_xdata()[0]), float(m.get_ydata()[0])) for m in markers) == [
        (-5.0, -5.0),
        (30.0, 8.0),
    ]
    rects = [p for p in ax.patches if p.get_width() == pytest.approx(1.0)]
    assert any(np.allclose(r.get_xy(), (29.5, 7.5)) for r in rects)  # the mapped beacon's box
    x0, x1, y0, y1 = ax.get_xlim() + ax.get_ylim()
    assert x0 < -5 and x1 > 30.5 and y0 < -5 and y1 > 8.5  # everything in view


def test_each_zoom_frames_its_consecutive_epochs(doc: dict[str, Any], figure: Any) -> None:
    zooms = sorted(a.get_gid() for a in figure.axes if a.get_gid().startswith("zoom-"))
    assert zooms == [f"zoom-{n}" for n in range(1, ZOOMS + 1)]
    epochs = doc["epochs"]
    seen = []
    for n in range(1, ZOOMS + 1):
        ax = _axes(figure, f"zoom-{n}")
        title = ax.get_title(loc="left")
        t0, t1 = (float(v) for v in title.split(" s\n")[0].split("t ")[1].split(" to "))
        shown = [e for e in epochs if t0 <= e["t"] <= t1]
        assert len(shown) in (ZOOM_EPOCHS, ZOOM_EPOCHS + 1)  # the box-less epoch 9 inside
        group = [e for e in shown if e["box"] is not None]
        assert len(group) == ZOOM_EPOCHS and f"{ZOOM_EPOCHS} epochs" in title
        x0, x1, y0, y1 = ax.get_xlim() + ax.get_ylim()
        for e in group:
            for p in (e["box"]["lo"], e["box"]["hi"], e["truth"], e["estimate"]):
                assert x0 < p[0] < x1 and y0 < p[1] < y1, (n, e["t"])
        assert x1 - x0 == pytest.approx(y1 - y0)
        seen.append(t0)
    assert seen == sorted(set(seen))


def test_zoom_groups_spread_along_the_path_and_never_overlap() -> None:
    still = np.zeros((10, 2))
    walking = np.column_stack([np.arange(1, 31), np.zeros(30)])
    groups = zoom_groups(np.vstack([still, walking]))  # 40 points, 30 m all walked at the end
    assert [len(g) for g in groups] == [ZOOM_EPOCHS] * ZOOMS
    assert all(a.stop <= b.start for a, b in itertools.pairwise(groups))
    # centred on the first point at 1/8, 3/8, 5/8, 7/8 of the 30 m: point 9 + ceil(that)
    centres = [g.start + ZOOM_EPOCHS // 2 for g in groups]
    assert centres == [9 + math.ceil(q * 30) for q in (1 / 8, 3 / 8, 5 / 8, 7 / 8)]
    assert zoom_groups(np.zeros((20, 2))) == [
        range(0, 4),
        range(5, 9),
        range(10, 14),
        range(15, 19),
    ]
    assert zoom_groups(np.zeros((3, 2))) == [range(0, 3)]
    assert zoom_groups(np.zeros((0, 2))) == []
    nan = np.full((8, 2), np.nan)  # no estimate anywhere: by index
    assert zoom_groups(nan) == [range(0, 4), range(4, 8)]


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> Files:
    return write_files(tmp_path_factory.mktemp("locate-plot"))


def test_the_command_writes_the_figure_with_the_result(files: Files, tmp_path: Path) -> None:
    from matplotlib.image import imread

    out, fig = tmp_path / "loc.json", tmp_path / "loc.png"
    run(files.argv(out, "--plot", str(fig)))
    assert json.loads(out.read_text())["format"] == "sosbox-range-locate"
    image = imread(fig)
    assert image.shape[0] > 500 and image.shape[1] > 500
    assert len(np.unique(image.reshape(-1, image.shape[-1]), axis=0)) > 100


def test_plot_without_matplotlib_is_one_line_before_any_work(
    files: Files,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    real = importlib.util.find_spec

    def find_spec(name: str, *args: Any) -> Any:
        return None if name == "matplotlib" else real(name, *args)

    monkeypatch.setattr(importlib.util, "find_spec", find_spec)
    run(files.argv(tmp_path / "loc.json", "--plot", str(tmp_path / "f.png")), status=2)
    lines = capsys.readouterr().err.splitlines()
    assert lines == [
        "sosbox: error: --plot needs matplotlib, which is not installed: pip install 'sosbox[plot]'"
    ]
    assert list(tmp_path.iterdir()) == []
