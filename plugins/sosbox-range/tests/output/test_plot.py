"""The map figure: decoded pixels, formats, labels, zooms, explored boxes, 3D.

The results are real searches on small synthetic data sets (string beacon ids,
a beacon at the edge of the map, two beacons close together, three injected
gross outliers), mapped in process with their search kept.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import synthetic
from cli_support import Run

from sosbox.plugin_api import Settings
from sosbox_range.io.measurements import load_measurements
from sosbox_range.mapping.batch import map_beacons
from sosbox_range.mapping.options import MapOptions
from sosbox_range.mapping.plan import MapPlan
from sosbox_range.mapping.results import MappingResult
from sosbox_range.output.plot import FORMATS, render, save_figure
from sosbox_range.output.plot_parts import colour, nice_length, zoom_title, zoom_window

Cli = Callable[..., Run]

#: Two beacons 0.6 m apart (their tags compete for the same place) and one at the
#: left edge of the map, next to the y-axis tick labels.
BEACONS = {
    "BA": np.array([3.1, -2.3]),
    "BB": np.array([3.6, -1.9]),
    "BC": np.array([-13.5, 9.2]),
}
#: In 3D, BA and BB are close in the side view (x, z), where labels used to overlap.
BEACONS_3D = {
    "z1": np.array([1.3, -2.2, 0.7]),
    "BA": np.array([-5.0, 4.0, -1.0]),
    "BB": np.array([-4.6, 4.5, 0.2]),
}
#: Ranges of beacon BC made 5 m too long: gross outliers, certified at small boxes.
CORRUPTED = (3, 11, 20)


def _result(tmp: Path, *, explored: bool, dim: int = 2) -> tuple[MappingResult, Any]:
    if dim == 2:
        pos, beacons = synthetic.circle(36), BEACONS
    else:
        pos, beacons = synthetic.lawnmower(dim=3), BEACONS_3D
    r = {b: synthetic.ranges(pos, x) for b, x in beacons.items()}
    if dim == 2:
        r["BC"][list(CORRUPTED)] += 5.0
    path = synthetic.write_measurements(tmp / f"r{dim}.csv", pos, beacons, r)
    settings = Settings(min_size=0.01, outlier_fraction=0.15, record_explored=explored)
    result = map_beacons(
        load_measurements(path),
        MapOptions(settings),
        truth={b: tuple(x) for b, x in beacons.items()},
        keep_search=True,
    )
    return result, pos


@pytest.fixture(scope="module")
def plain(tmp_path_factory: pytest.TempPathFactory) -> tuple[MappingResult, Any]:
    return _result(tmp_path_factory.mktemp("plain"), explored=False)


@pytest.fixture(scope="module")
def explored(tmp_path_factory: pytest.TempPathFactory) -> tuple[MappingResult, Any]:
    return _result(tmp_path_factory.mktemp("explored"), explored=True)


def _bytes(result: MappingResult, pos: Any, fmt: str, **kw: Any) -> bytes:
    buf = io.BytesIO()
    save_figure(buf, result, pos, fmt=fmt, **kw)
    return buf.getvalue()


def _axes(fig: Any, gid: str) -> Any:
    (ax,) = [a for a in fig.axes if a.get_gid() == gid]
    return ax


def test_the_png_decodes_to_the_figure_size_and_is_not_blank(plain: Any) -> None:
    from matplotlib.image import imread

    result, pos = plain
    data = _bytes(result, pos, "png")
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    image = imread(io.BytesIO(data))
    fig = render(result, pos)
    tight = fig.get_tightbbox(fig.canvas.get_renderer())  # inches
    expected = ((tight.height + 0.24) * 110, (tight.width + 0.24) * 110)
    assert image.shape[0] == pytest.approx(expected[0], abs=2)
    assert image.shape[1] == pytest.approx(expected[1], abs=2)
    assert image.shape[0] > 600 and image.shape[1] > 1000  # readable in a paper column pair
    rgb = np.round(image[..., :3] * 255).astype(int).reshape(-1, 3)
    assert len(np.unique(rgb, axis=0)) > 200  # lines, fills and text, not a blank canvas


def test_each_zoom_shows_its_beacon_in_its_colour(plain: Any) -> None:
    """Pixels of the beacon's colour (box outline, leaves) inside every zoom's frame."""
    from matplotlib.colors import to_rgb
    from matplotlib.image import imread

    result, pos = plain
    fig = render(result, pos)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi)  # no tight crop: pixels = display coords
    image = imread(io.BytesIO(buf.getvalue()))[..., :3]
    height = image.shape[0]
    for k, b in enumerate(result.beacons):
        frame = _axes(fig, f"zoom-{b.id}-xy").get_window_extent().padded(-4)  # spines out
        inside = image[
            int(height - frame.y1) : int(height - frame.y0), int(frame.x0) : int(frame.x1)
        ]
        close = np.linalg.norm(inside - np.asarray(to_rgb(colour(k))), axis=-1) < 0.08
        non_white = np.any(inside < 0.95, axis=-1)
        assert close.sum() > 100, b.id  # the box outline alone is hundreds of pixels
        assert non_white.mean() > 0.02, b.id


def test_zoom_windows_frame_the_box_and_the_truth(plain: Any) -> None:
    result, _ = plain
    for b in result.beacons:
        assert b.box is not None and b.truth is not None
        x0, x1, y0, y1 = zoom_window(b, (0, 1))
        pts = np.vstack([b.box[0], b.box[1], b.truth])
        assert np.all((x0 < pts[:, 0]) & (pts[:, 0] < x1) & (y0 < pts[:, 1]) & (pts[:, 1] < y1))
        extent = float(np.max(pts.max(axis=0) - pts.min(axis=0)))
        assert x1 - x0 == pytest.approx(y1 - y0)
        assert x1 - x0 == pytest.approx(max(1.6 * extent, 0.02))
        # a box of a few cm² fills a good part of its zoom, unlike on the 25 m map
        assert (b.box[1][0] - b.box[0][0]) / (x1 - x0) > 0.05


@pytest.mark.parametrize(
    ("span", "length"), [(10.0, 2.0), (2.4, 0.5), (90.0, 20.0), (1.0, 0.2), (0.04, 0.01)]
)
def test_scale_bar_length_is_a_round_quarter_at_most(span: float, length: float) -> None:
    assert nice_length(span) == pytest.approx(length)


def _check_tags(fig: Any, view: str, ids: list[str]) -> None:
    """The tags of ``view`` name ``ids``, lie inside its axes and overlap no other tag."""
    fig.canvas.draw()  # places the tags' frames
    renderer = fig.canvas.get_renderer()
    ax = _axes(fig, view)
    tags = [t for t in ax.texts if (t.get_gid() or "").startswith("tag-")]
    assert sorted(t.get_text() for t in tags) == sorted(ids)
    frame = ax.get_window_extent(renderer)
    boxes = [t.get_bbox_patch().get_window_extent(renderer) for t in tags]
    for t, box in zip(tags, boxes, strict=True):
        assert frame.x0 <= box.x0 and box.x1 <= frame.x1, t.get_text()  # clear of y ticks
        assert frame.y0 <= box.y0 and box.y1 <= frame.y1, t.get_text()  # clear of x ticks
    for a in range(len(boxes)):
        for b in range(a + 1, len(boxes)):
            assert not boxes[a].overlaps(boxes[b]), (tags[a].get_text(), tags[b].get_text())


def test_tags_name_the_real_ids_inside_the_axes_and_apart(plain: Any) -> None:
    result, pos = plain
    _check_tags(render(result, pos), "overview-xy", ["BA", "BB", "BC"])  # not "BBA"


def test_zoom_titles_give_the_id_size_error_and_outlier_counts(plain: Any) -> None:
    result, pos = plain
    fig = render(result, pos)
    bc = result.beacon("BC")
    # the three corrupted ranges are certified wrong everywhere in the small final box
    assert bc.outliers == len(CORRUPTED) and bc.outliers_tolerated == 5
    title = _axes(fig, "zoom-BC-xy").get_title(loc="left")
    assert title == zoom_title(bc)
    assert title.startswith(f"beacon BC: {bc.size:.3g} m², error {bc.error:.2g} m\n")
    assert title.endswith("outliers: 3 certified, 5 tolerated of 36")
    ba = _axes(fig, "zoom-BA-xy").get_title(loc="left")
    assert ba.startswith("beacon BA: ") and "none certified, 5 tolerated of 36" in ba
    assert "r = " not in title + ba


def _mapped(tmp: Path, **options: Any) -> tuple[MappingResult, Any]:
    """The 2D data set without a truth file, mapped with ``options``."""
    pos = synthetic.circle(36)
    r = {b: synthetic.ranges(pos, x) for b, x in BEACONS.items()}
    r["BC"][list(CORRUPTED)] += 5.0
    path = synthetic.write_measurements(tmp / "r.csv", pos, BEACONS, r)
    return map_beacons(load_measurements(path), MapOptions(**options), keep_search=True), pos


def test_an_empty_beacon_says_so_in_its_zoom(tmp_path: Path) -> None:
    result, pos = _mapped(tmp_path, settings=Settings(min_size=0.01))  # no outlier tolerated
    bc = result.beacon("BC")
    assert bc.status == "empty" and bc.box is None and bc.truth is None
    fig = render(result, pos)
    zoom = _axes(fig, "zoom-BC-xy")
    assert zoom.get_title(loc="left") == "beacon BC: empty\n36 ranges"
    assert [t.get_text() for t in zoom.texts] == ["no box"]
    _check_tags(fig, "overview-xy", ["BA", "BB"])  # a beacon without a position has no tag


def test_a_baseline_figure_shows_its_estimates(tmp_path: Path) -> None:
    result, pos = _mapped(tmp_path, method="trilat")
    fig = render(result, pos)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["robot positions", "trilat estimate"]  # no boxes, leaves or clusters
    titles = [t.get_text() for t in fig.texts]  # the suptitle is one (matplotlib 3.7: no getter)
    assert "Robot trajectory and beacon estimates (trilat)" in titles
    for b in result.beacons:
        assert b.point is not None
        zoom = _axes(fig, f"zoom-{b.id}-xy")
        (cross,) = [line for line in zoom.lines if line.get_marker() == "x"]
        assert (cross.get_xdata()[0], cross.get_ydata()[0]) == pytest.approx(b.point)
        x0, x1 = zoom.get_xlim()
        assert x0 < b.point[0] < x1
    _check_tags(fig, "overview-xy", list(BEACONS))


def test_svg_keeps_the_ids_as_text_and_is_reproducible(plain: Any) -> None:
    result, pos = plain
    first = _bytes(result, pos, "svg")
    assert first.startswith(b"<?xml") and b"<svg" in first[:400]
    for beacon_id in (b"BA", b"BB", b"BC"):
        assert b">" + beacon_id + b"<" in first  # the tag, as an SVG text element
        assert b"beacon " + beacon_id + b":" in first
    assert _bytes(result, pos, "svg") == first


def test_pdf_is_written_and_reproducible(plain: Any) -> None:
    result, pos = plain
    first = _bytes(result, pos, "pdf")
    assert first.startswith(b"%PDF-") and first.rstrip().endswith(b"%%EOF")
    assert _bytes(result, pos, "pdf") == first


def test_png_is_reproducible(plain: Any) -> None:
    result, pos = plain
    assert _bytes(result, pos, "png") == _bytes(result, pos, "png")


def test_an_unknown_format_is_refused() -> None:
    assert FORMATS == ("png", "svg", "pdf")
    with pytest.raises(ValueError, match="choose from png, svg, pdf"):
        save_figure(io.BytesIO(), None, np.zeros((1, 2)), fmt="jpg")  # type: ignore[arg-type]


def _explored_patches(fig: Any) -> int:
    """Boxes in the faint collections (the explored boxes) of every panel."""
    return sum(len(c.get_paths()) for ax in fig.axes for c in ax.collections if c.get_zorder() == 1)


def test_explored_boxes_are_drawn_only_when_asked(explored: Any, plain: Any) -> None:
    result, pos = explored
    n_explored = sum(len(lo) for b in result.beacons for lo, _ in b.search.explored)
    assert n_explored > 10
    off, on = render(result, pos, show_explored=False), render(result, pos, show_explored=True)
    assert _explored_patches(off) == 0
    assert 0 < _explored_patches(on) <= 4 * n_explored  # overview and zooms, small ones culled
    assert _explored_patches(render(result, pos)) == _explored_patches(on)  # recorded: drawn
    assert _explored_patches(render(*plain)) == 0  # not recorded: nothing to draw
    labels = [t.get_text() for t in on.legends[0].get_texts()]
    assert "boxes explored" in labels
    assert "boxes explored" not in [t.get_text() for t in off.legends[0].get_texts()]
    assert _bytes(result, pos, "png", show_explored=False) != _bytes(
        result, pos, "png", show_explored=True
    )


def test_3d_figure_has_top_and_side_views_and_zooms(tmp_path: Path) -> None:
    from matplotlib.image import imread

    result, pos = _result(tmp_path, explored=False, dim=3)
    fig = render(result, pos)
    gids = {ax.get_gid() for ax in fig.axes}
    views = {f"zoom-{b}-{v}" for b in BEACONS_3D for v in ("xy", "xz")}
    assert {"overview-xy", "overview-xz", *views} <= gids
    for view in ("overview-xy", "overview-xz"):
        _check_tags(fig, view, list(BEACONS_3D))
    assert "m³" in _axes(fig, "zoom-z1-xy").get_title(loc="left")
    image = imread(io.BytesIO(_bytes(result, pos, "png")))
    assert image.shape[0] > 600 and image[..., :3].std() > 0.05


# ---- the command line ------------------------------------------------------------------


@pytest.fixture
def small(tmp_path: Path) -> Path:
    pos = synthetic.circle(24)
    beacons = {"BA": BEACONS["BA"]}
    r = {"BA": synthetic.ranges(pos, beacons["BA"])}
    return synthetic.write_measurements(tmp_path / "ranges.csv", pos, beacons, r)


@pytest.mark.parametrize("suffix", [".png", ".svg", ".pdf", ".PDF"])
def test_map_writes_the_format_its_suffix_names(
    sosbox_cli: Cli, small: Path, tmp_path: Path, suffix: str
) -> None:
    target = tmp_path / f"fig{suffix}"
    run = sosbox_cli("map", small, "--min-size", "0.01", "--plot", target, "--quiet")
    assert run.returncode == 0, run.stderr
    magic = {".png": b"\x89PNG", ".svg": b"<?xml", ".pdf": b"%PDF-"}[suffix.lower()]
    assert target.read_bytes().startswith(magic)


@pytest.mark.parametrize("name", ["fig.jpg", "fig", "fig.png.bak"])
def test_map_refuses_other_suffixes_in_one_line(
    sosbox_cli: Cli, small: Path, tmp_path: Path, name: str
) -> None:
    run = sosbox_cli("map", small, "--plot", tmp_path / name)
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr
    assert "must end in .png, .svg or .pdf" in run.stderr and name in run.stderr
    assert not (tmp_path / name).exists()


def test_show_explored_needs_plot(sosbox_cli: Cli, small: Path) -> None:
    run = sosbox_cli("map", small, "--show-explored")
    assert run.returncode == 2 and run.stderr.count("\n") == 1
    assert "--show-explored" in run.stderr and "--plot" in run.stderr


def test_show_explored_changes_the_figure(sosbox_cli: Cli, small: Path, tmp_path: Path) -> None:
    figs = []
    for extra in ((), ("--show-explored",)):
        target = tmp_path / f"fig{len(figs)}.svg"
        run = sosbox_cli("map", small, "--min-size", "0.01", "--plot", target, "--quiet", *extra)
        assert run.returncode == 0, run.stderr
        figs.append(target.read_text())
    assert "boxes explored" not in figs[0] and "boxes explored" in figs[1]
    assert len(figs[1]) > len(figs[0])


def test_only_show_explored_records_the_explored_boxes(
    small: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The cost of recording them is paid for --show-explored, not for every --plot."""
    import sosbox_range.mapping.batch as mapping
    from sosbox.cli.main import main

    seen: list[tuple[bool, bool]] = []
    real = mapping.run_plan

    def spy(plan: MapPlan, **kw: Any) -> MappingResult:
        seen.append((plan.options.settings.record_explored, kw["keep_search"]))
        return real(plan, **kw)

    monkeypatch.setattr(mapping, "run_plan", spy)
    base = ["map", str(small), "--min-size", "0.01", "--quiet"]
    assert main([*base, "--plot", str(tmp_path / "a.png")]) == 0
    assert main([*base, "--plot", str(tmp_path / "b.png"), "--show-explored"]) == 0
    assert main(base) == 0
    # the zooms need the leaves (keep_search) with every --plot; explored boxes only on demand
    assert seen == [(False, True), (True, True), (False, False)]


def test_the_docs_show_the_demo_figure() -> None:
    """docs/images/plaza1-map.png: a small PNG the README and the range docs show."""
    from matplotlib.image import imread

    root = Path(__file__).resolve().parents[4]
    image = root / "docs" / "images" / "plaza1-map.png"
    assert image.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert image.stat().st_size < 300_000
    pixels = imread(image)
    assert pixels.shape[0] > 600 and pixels.shape[1] > 1000 and pixels[..., :3].std() > 0.05
    assert "](docs/images/plaza1-map.png)" in (root / "README.md").read_text()
    assert "](images/plaza1-map.png)" in (root / "docs" / "range-mapping.md").read_text()
