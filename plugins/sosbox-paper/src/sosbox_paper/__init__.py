"""sosbox-paper: the reference paper's experiments, rerun with sosbox-range.

The paper's four scenarios (:mod:`sosbox_paper.scenarios`), its Tables 1-4
and Figures 2-11 (:mod:`sosbox_paper.runs`), and the report that sets our
numbers beside the paper's (:mod:`sosbox_paper.report`), behind the
``sosbox reproduce`` command (:mod:`sosbox_paper.reproduce`)::

    from sosbox_paper.reproduce import reproduce

    repro = reproduce("out/reproduction", quick=True)
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
