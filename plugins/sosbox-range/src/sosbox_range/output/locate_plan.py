"""Where and how ``sosbox locate`` writes its result: format, standard output, stream, resume.

:meth:`LocatePlan.from_args` checks ``-o``, ``--format``, ``--crs``,
``--plot`` and ``--resume`` before any work (and reads the file to resume);
:meth:`LocatePlan.start` refuses a file another run wrote
(:mod:`~sosbox_range.output.locate_fingerprint`); :meth:`LocatePlan.begin` and
:meth:`LocatePlan.on_search` stream a JSON Lines file's header and each
epoch's own search as it ends (:mod:`~sosbox_range.output.locate_jsonl`);
:meth:`LocatePlan.write` writes ``-o`` and ``--plot`` together at the end,
atomically (a streamed file is replaced by its final lines), or the result to
standard output with ``-o -`` (nothing is streamed there: the final lines need
every epoch).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from sosbox.plugin_api import (
    ConfigError,
    Writer,
    check_distinct,
    check_writable,
    standard_output,
    write_fully,
    write_together,
)
from sosbox_range.localization.epoch_search import EpochBox
from sosbox_range.output.document import software, units
from sosbox_range.output.formats import (
    STDOUT,
    check_crs,
    choose_format,
    get_format,
    listed,
    names_with,
)
from sosbox_range.output.jsonl_stream import JsonlStream, abandon
from sosbox_range.output.locate_document import FORMAT, FORMAT_VERSION
from sosbox_range.output.locate_fingerprint import LocateFingerprint
from sosbox_range.output.locate_formats import LOCATE_FORMATS, LOCATE_SUFFIXES, render_locate
from sosbox_range.output.locate_jsonl import (
    LocateResumed,
    header_line,
    jsonl_lines,
    own_line,
    read_locate_stream,
)
from sosbox_range.output.locate_plot import PLOT_SUFFIXES, check_plotting

__all__ = ["LocatePlan"]


@dataclass
class LocatePlan:
    """The checked output flags of one ``sosbox locate`` run.

    Attributes
    ----------
    path
        ``-o``: a file or ``"-"`` (standard output).
    fmt
        One of :data:`~sosbox_range.output.locate_formats.LOCATE_FORMATS`.
    crs
        The declared ``EPSG:CODE`` (GeoJSON only).
    plot
        ``--plot``: the figure's file (None: no figure).
    resumed
        What the file to resume holds (empty without ``--resume``).
    stream
        The JSON Lines stream (``-o FILE.jsonl`` only).
    fingerprint
        The run's fingerprint (set by :meth:`start`).
    """

    path: str
    fmt: str
    crs: str | None = None
    plot: str | None = None
    resumed: LocateResumed = field(default_factory=LocateResumed)
    stream: JsonlStream | None = None
    fingerprint: LocateFingerprint | None = None
    _header: dict[str, Any] | None = field(default=None, repr=False)

    @classmethod
    def from_args(
        cls, args: argparse.Namespace, inputs: Mapping[str, str | Path | None]
    ) -> LocatePlan:
        """The plan of the output flags; ``inputs`` (label -> path) must not be overwritten.

        Raises
        ------
        ConfigError
            An output that cannot be written or is an input, a name of ``-o``
            whose suffix names no format (without ``--format``), contradicting
            flags (:func:`~sosbox_range.output.formats.choose_format`), ``--crs``
            for another format than GeoJSON, a ``--plot`` suffix that names no
            figure format or no matplotlib, ``--resume`` without a JSON Lines
            file, or a file to resume of another command.
        DataError
            The file to resume is not a JSON Lines result.
        """
        path = str(args.output)
        output = None if path == STDOUT else path
        check_distinct({"-o": output, "--plot": args.plot}, inputs)
        for flag, target in (("-o", output), ("--plot", args.plot)):
            if target:
                check_writable(target, flag)
        if args.plot:
            if Path(args.plot).suffix.lower() not in PLOT_SUFFIXES:
                raise ConfigError(
                    f"--plot: {args.plot} must end in {', '.join(PLOT_SUFFIXES[:-1])} or "
                    f"{PLOT_SUFFIXES[-1]} (the suffix chooses the figure format)"
                )
            check_plotting()
        suffix = Path(path).suffix.lower()
        if args.format is None and output is not None and suffix not in LOCATE_SUFFIXES:
            raise ConfigError(
                f"-o {path}: {f'the suffix {suffix}' if suffix else 'a name without a suffix'} "
                f"names no format; end it in {listed(tuple(LOCATE_SUFFIXES), 'or')}, or give "
                "--format"
            )
        fmt = choose_format(args.format, path, LOCATE_FORMATS)
        plan = cls(path, fmt, check_crs(args.crs, fmt, LOCATE_FORMATS), args.plot)
        streams = get_format(fmt, LOCATE_FORMATS).streams
        if args.resume:
            if not streams or output is None:
                stream = get_format(names_with("streams", LOCATE_FORMATS)[0], LOCATE_FORMATS)
                raise ConfigError(
                    f"--resume continues a JSON Lines file: use -o FILE{stream.suffixes[0]} "
                    f"(or --format {stream.name} -o FILE); -o {path} ({fmt}) given"
                )
            plan.resumed = read_locate_stream(path)
        if streams and output is not None:
            keep = plan.resumed.kept if plan.resumed.header is not None else 0
            plan.stream = JsonlStream(output, keep, key=None)
        return plan

    @property
    def to_stdout(self) -> bool:
        """Whether the result goes to standard output (the summary then goes to stderr)."""
        return self.path == STDOUT

    def start(self, fingerprint: LocateFingerprint) -> None:
        """Take the run's fingerprint; refuse a resumed file whose header's differs.

        Raises
        ------
        ConfigError
            The file was written with other settings or from other inputs.
        """
        self.fingerprint = fingerprint
        if self.resumed.header is not None:
            fingerprint.check(self.path, self.resumed.header.get("fingerprint"))
        if self.resumed.truncated:
            print(
                f"sosbox: warning: --resume: {self.path}: its last line was cut short; "
                "dropped (that epoch is searched again)",
                file=sys.stderr,
            )

    def resumed_band(self) -> tuple[float, dict[str, Any] | None] | None:
        """``(error_bound, chosen)`` of the resumed file's header (None: no such header).

        With a matching fingerprint the band chosen from the data is the one
        this run would choose (the same data and settings), so it is not chosen again.
        """
        header = self.resumed.header
        settings = header.get("settings") if header is not None else None
        if not isinstance(settings, dict) or not isinstance(settings.get("error_bound"), float):
            return None
        chosen = settings.get("chosen")
        return settings["error_bound"], chosen if isinstance(chosen, dict) else None

    @property
    def known(self) -> dict[float, EpochBox]:
        """Epoch time -> the own search result the resumed file holds."""
        return self.resumed.own

    def begin(self, settings: dict[str, Any]) -> None:
        """The header of a new JSON Lines file (``settings``: those known so far), streamed
        with the first own line: a run refused before any search leaves an existing file
        alone."""
        if self.stream is None or self.resumed.header is not None:
            return
        assert self.fingerprint is not None
        head = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "software": software(),
            "units": units(2),
            "settings": settings,
        }
        self._header = header_line(head, self.fingerprint.member())

    def on_search(self, own: EpochBox) -> None:
        """Stream one epoch's own search result (JSON Lines to a file only)."""
        if self.stream is not None:
            if self._header is not None:
                header, self._header = self._header, None
                self.stream.write(header)
            self.stream.write(own_line(own))

    def close(self) -> None:
        """Close the stream (after the searches, or when they fail)."""
        if self.stream is not None:
            self.stream.close()

    @contextlib.contextmanager
    def summary_stream(self) -> Iterator[None]:
        """Where the summary goes: standard output, or standard error with ``-o -``."""
        if not self.to_stdout:
            yield
            return
        with contextlib.redirect_stdout(sys.stderr):
            yield

    def content(self, doc: dict[str, Any]) -> bytes:
        """The bytes of ``-o``: ``doc`` in the format (JSON Lines with the fingerprint)."""
        if get_format(self.fmt, LOCATE_FORMATS).streams:
            member = None if self.fingerprint is None else self.fingerprint.member()
            return jsonl_lines(doc, member)
        return render_locate(doc, self.fmt, self.crs)

    def write(self, doc: dict[str, Any]) -> None:
        """Write ``-o`` and ``--plot`` together (neither if one fails), then standard output.

        Raises
        ------
        ConfigError
            A file or standard output cannot be written.
        """
        data = self.content(doc)
        files: list[tuple[str, Writer]] = []
        if not self.to_stdout:

            def dump(fh: IO[bytes]) -> None:
                fh.write(data)

            files.append((self.path, dump))
        if self.plot:
            from sosbox_range.output.locate_plot import save_locate_figure

            fmt = Path(self.plot).suffix.lower()[1:]

            def draw(fh: IO[bytes]) -> None:
                save_locate_figure(fh, doc, fmt=fmt)

            files.append((self.plot, draw))
        try:
            write_together(files)
        except ConfigError as exc:
            raise self._explain(exc) from None
        if self.to_stdout:
            out = standard_output()
            try:
                write_fully(out, data)
            except OSError as exc:
                abandon(out)
                raise ConfigError(
                    f"-o -: cannot write to standard output ({exc.strerror or exc})"
                ) from None

    def _explain(self, error: ConfigError) -> ConfigError:
        """``error`` of the final write, saying what a streamed JSON Lines file still holds."""
        if self.stream is None or not Path(self.path).is_file():
            return error
        return ConfigError(
            f"{error}; {self.path} keeps every epoch searched: make room and run again "
            "with --resume"
        )
