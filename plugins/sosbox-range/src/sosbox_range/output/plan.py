"""Where and how ``sosbox map`` writes its result: format, standard output, streaming, resume.

:meth:`OutputPlan.from_args` checks the output flags before any work (and
reads the file to resume); :meth:`OutputPlan.remaining` refuses a file to
resume that another run wrote (:mod:`sosbox_range.output.fingerprint`);
:meth:`OutputPlan.on_result` streams a JSON Lines file as beacons finish;
:meth:`OutputPlan.files` and :meth:`OutputPlan.emit` write the result at the
end.  A JSON Lines file written in place holds the lines in completion order
while the run goes on; at the end it is replaced (atomically) by the same
lines in beacon order, those of a resumed run included, so it does not depend
on the order the beacons finished in.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import IO, TYPE_CHECKING, Any

from sosbox.plugin_api import ConfigError, Writer, standard_output, write_fully
from sosbox_range.mapping.options import MapOptions
from sosbox_range.mapping.results import BeaconOutcome, MappingResult
from sosbox_range.output.document import beacon_to_dict, to_dict
from sosbox_range.output.fingerprint import RunFingerprint
from sosbox_range.output.formats import (
    STDOUT,
    check_crs,
    choose_format,
    get_format,
    listed,
    names_with,
    render,
)
from sosbox_range.output.jsonl_stream import JsonlStream, Resumed, abandon, read_stream

if TYPE_CHECKING:
    from sosbox_range.io.measurements import Measurements

__all__ = ["OutputPlan"]


@dataclass
class OutputPlan:
    """The checked output flags of one ``sosbox map`` run.

    Attributes
    ----------
    path
        ``-o``: a file, ``"-"`` (standard output) or None (no result written).
    fmt
        One of :data:`~sosbox_range.output.formats.FORMATS`.
    crs
        The declared ``EPSG:CODE`` (GeoJSON only).
    leaves
        Whether every beacon's leaves are written (``leaf_boxes``).
    resumed
        The beacons of the file resumed (empty without ``--resume``).
    stream
        The JSON Lines stream (a streaming format only: ``jsonl``).
    fingerprint
        The run's fingerprint, added to every JSON Lines line (None: no
        ``fingerprint`` member; set by :meth:`remaining`).
    """

    path: str | None
    fmt: str
    crs: str | None = None
    leaves: bool = False
    resumed: Resumed = field(default_factory=Resumed)
    stream: JsonlStream | None = None
    fingerprint: RunFingerprint | None = None

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> OutputPlan:
        """The plan of ``-o``, ``--format``, ``--crs``, ``--leaves`` and ``--resume``.

        Raises
        ------
        ConfigError
            Contradicting flags (see :func:`~sosbox_range.output.formats.choose_format`),
            ``--leaves`` with a format without leaves, ``--resume`` without a JSON Lines
            file (or with ``--plot``).
        DataError
            The file to resume is not a JSON Lines result.
        ConfigError
            The file to resume has no fingerprint.
        """
        path = args.output
        fmt = choose_format(args.format, path)
        crs = check_crs(args.crs, fmt)
        record = get_format(fmt)
        if args.leaves and not record.leaves:
            leafy = listed(names_with("leaves"), "and")
            raise ConfigError(f"--leaves: leaves are written in {leafy} only, not {fmt}")
        plan = cls(path, fmt, crs, bool(args.leaves))
        if args.resume:
            if not record.streams or path in (None, STDOUT):
                given = "no -o" if path is None else f"-o {path} ({fmt})"
                stream = get_format(names_with("streams")[0])
                raise ConfigError(
                    f"--resume continues a JSON Lines file: use -o FILE{stream.suffixes[0]} "
                    f"(or --format {stream.name} -o FILE); {given} given"
                )
            if args.plot:
                raise ConfigError(
                    "--resume draws no figure (the resumed beacons' searches are not kept); "
                    "drop --plot"
                )
            plan.resumed = read_stream(path)
        if record.streams and path is not None:
            target: Any = standard_output() if path == STDOUT else path
            plan.stream = JsonlStream(target, plan.resumed.kept)
        return plan

    @property
    def to_stdout(self) -> bool:
        """Whether the result goes to standard output (the table then goes to stderr)."""
        return self.path == STDOUT

    def remaining(
        self,
        data: Measurements,
        options: MapOptions,
        truth: Mapping[str, Sequence[float]] | None = None,
    ) -> list[str]:
        """The beacons of ``data`` still to map; refuse a resumed file another run wrote.

        A JSON Lines output gets the run's fingerprint
        (:class:`~sosbox_range.output.fingerprint.RunFingerprint`): every resumed line's
        must equal it, and every new line carries it.  A warning line on stderr
        lists the resumed lines not kept.

        Raises
        ------
        ConfigError
            The resumed file holds a beacon that ``data`` does not, or a line
            whose settings, measurements or truth differ from this run's.
        """
        ids = data.ids
        foreign = [i for i in self.resumed.beacons if i not in ids]
        if foreign:
            raise ConfigError(
                f"--resume: {self.path} holds beacon {foreign[0]!r}, which this run does not "
                f"map (beacons: {', '.join(ids)}); was it written by another run?"
            )
        if self.stream is not None:
            self.fingerprint = RunFingerprint.of(options, data, truth, self.leaves)
            self.fingerprint.check(str(self.path), self.resumed.beacons)
        dropped = self.dropped_warning()
        if dropped is not None:
            print(f"sosbox: warning: {dropped}", file=sys.stderr)
        return [i for i in ids if i not in self.resumed.beacons]

    def dropped_warning(self) -> str | None:
        """One line for the resumed file's lines that are not kept (None if none)."""
        dropped = self.resumed.dropped
        if not dropped:
            return None
        which = "; ".join(f"line {d.line} (beacon {d.id!r}): {d.reason}" for d in dropped)
        return f"--resume: {self.path}: not kept (the beacon is mapped again): {which}"

    def on_result(self, result: BeaconOutcome) -> None:
        """Stream ``result``'s line (JSON Lines output only)."""
        if self.stream is not None:
            line = beacon_to_dict(result, self.leaves)
            if self.fingerprint is not None:
                line["fingerprint"] = self.fingerprint.member(result.id)
            self.stream.write(line)

    def close(self) -> None:
        """Close the stream (after the run, or when it fails)."""
        if self.stream is not None:
            self.stream.close()

    def statuses(self, result: MappingResult | None) -> list[tuple[str, str]]:
        """``(id, status)`` of every beacon of the run, the resumed ones first."""
        old = [(i, str(b.get("status"))) for i, b in self.resumed.beacons.items()]
        return old + ([] if result is None else [(b.id, b.status) for b in result.beacons])

    def files(
        self, result: MappingResult | None, inputs: dict[str, Any], order: Sequence[str]
    ) -> list[tuple[str, Writer]]:
        """The output file to write atomically at the end (none for ``-o -`` or no ``-o``).

        A JSON Lines file gets its lines in the beacon ``order``.
        """
        if self.path is None or self.to_stdout:
            return []
        data = self._content(result, inputs, order)

        def dump(fh: IO[bytes]) -> None:
            fh.write(data)

        return [(self.path, dump)]

    def emit(self, result: MappingResult | None, inputs: dict[str, Any]) -> None:
        """Write the result to standard output with ``-o -`` (JSON Lines were streamed)."""
        if self.to_stdout and not get_format(self.fmt).streams and result is not None:
            out = standard_output()
            data = self._content(result, inputs, ())
            try:
                write_fully(out, data)
            except OSError as exc:
                abandon(out)
                raise ConfigError(
                    f"-o -: cannot write to standard output ({exc.strerror or exc})"
                ) from None

    def show(self, lines: Sequence[str]) -> None:
        """Print ``lines`` (the table) to stdout, or to stderr with ``-o -``.

        Raises
        ------
        ConfigError
            The stream cannot take them (a full disk).
        """
        stream = sys.stderr if self.to_stdout else sys.stdout
        if not lines or stream is None:  # started with the stream closed (``>&-``)
            return
        try:
            print("\n".join(lines), file=stream)
            stream.flush()
        except OSError as exc:
            abandon(stream)
            where = "standard error" if self.to_stdout else "standard output"
            raise ConfigError(
                f"cannot write the table to {where} ({exc.strerror or exc})"
            ) from None

    def explain(self, error: ConfigError) -> ConfigError:
        """``error`` of the final write, saying what a streamed JSON Lines file still holds."""
        if self.stream is None or self.to_stdout:
            return error
        if not (self.stream.lines or self.resumed.lines):
            return error
        return ConfigError(
            f"{error}; {self.path} keeps every beacon streamed (in completion order): "
            "make room and run again with --resume"
        )

    def _content(
        self, result: MappingResult | None, inputs: dict[str, Any], order: Sequence[str]
    ) -> bytes:
        if get_format(self.fmt).streams:
            assert self.stream is not None
            lines = {**self.resumed.lines, **self.stream.lines}
            return b"".join(lines[i] for i in order if i in lines)
        assert result is not None
        return render(to_dict(result, inputs, self.leaves), self.fmt, self.crs)
