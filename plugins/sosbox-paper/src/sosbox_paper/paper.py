"""What the reference paper published: its settings, Tables 1-4 and figure captions.

Our reruns (:mod:`sosbox_paper.runs`) use these settings and the report
(:mod:`sosbox_paper.report`) prints these numbers beside ours.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "BASELINE_METHODS",
    "BOX_FIGURES",
    "FRACTIONS",
    "MIN_AREA",
    "NOISE_LABEL",
    "PAPER_TABLES",
    "STYLE",
    "PaperRow",
]

#: Minimal box area of the paper's simulations (m²).
MIN_AREA = 0.01
#: The paper's tolerated outlier fractions.
FRACTIONS = (0.0, 0.05, 0.10, 0.20)
#: Baselines compared in the sweep (section 4.4), plus the robust refinement.
BASELINE_METHODS = ("trilat", "lm", "occgrid", "robust-lm")


@dataclass(frozen=True)
class PaperRow:
    """One row of the paper's Tables 1-4: box area per beacon and Matlab cputime."""

    areas: tuple[float, ...]
    cputime: float


#: Table number -> (scenario, {(noise, tolerated fraction): row}), as printed.
PAPER_TABLES: dict[int, tuple[str, dict[tuple[str, float], PaperRow]]] = {
    1: (
        "scenario1",
        {
            ("none", 0.0): PaperRow((0.171, 0.012, 0.049), 8.4),
            ("none", 0.05): PaperRow((0.171, 0.012, 0.049), 20.5),
        },
    ),
    2: (
        "scenario2",
        {
            ("none", 0.0): PaperRow((0.014, 0.014, 0.027, 0.027), 23.8),
            ("none", 0.05): PaperRow((0.014, 0.014, 0.027, 0.027), 44.5),
        },
    ),
    3: (
        "scenario3",
        {
            ("none", 0.0): PaperRow((0.018, 0.018, 0.018, 0.018, 0.037, 0.018), 816.4),
            ("noise1", 0.0): PaperRow((2.34, 0.58, 4.69, 1.56, 2.08, 9.37), 433.8),
            ("noise1", 0.05): PaperRow((0.29, 0.19, 0.15, 0.29, 4.69, 0.15), 649.9),
            ("noise1", 0.10): PaperRow((0.15, 0.29, 0.15, 0.29, 2.34, 0.15), 743.2),
            ("noise1", 0.20): PaperRow((0.15, 0.58, 0.15, 0.44, 0.58, 0.15), 990.9),
        },
    ),
    4: (
        "scenario4",
        {
            ("none", 0.0): PaperRow((0.015, 0.015, 0.015, 0.046), 896.5),
            ("noise1", 0.0): PaperRow((31.64, 126.56, 126.56, 42.19), 338.7),
            ("noise1", 0.05): PaperRow((31.64, 31.64, 63.28, 42.19), 371.6),
            ("noise1", 0.10): PaperRow((15.82, 31.64, 63.28, 126.56), 448.9),
            ("noise2", 0.0): PaperRow((42.19, 63.28, 253.12, 506.25), 224.8),
            ("noise2", 0.05): PaperRow((253.12, 15.82, 42.19, 31.64), 321.2),
            ("noise2", 0.10): PaperRow((15.82, 15.82, 10.55, 47.46), 390.0),
        },
    ),
}

#: (scenario, noise, tolerated fraction) -> (file stem, caption) of the box figures.
BOX_FIGURES: dict[tuple[str, str, float], tuple[str, str]] = {
    ("scenario1", "none", 0.0): ("fig02_scenario1", "Figures 1-2: Scenario 1, no noise"),
    ("scenario2", "none", 0.0): ("fig03_scenario2", "Figure 3: Scenario 2, no noise"),
    ("scenario3", "noise1", 0.0): (
        "fig04-05_scenario3_noise1_0",
        "Figures 4-5: Scenario 3, Noise 1, 0 % outliers tolerated",
    ),
    ("scenario3", "noise1", 0.10): (
        "fig06_scenario3_noise1_10",
        "Figure 6: Scenario 3, Noise 1, 10 % outliers tolerated",
    ),
    ("scenario4", "noise1", 0.10): (
        "fig07-08_scenario4_noise1_10",
        "Figures 7-8: Scenario 4, Noise 1, 10 % outliers tolerated",
    ),
    ("scenario4", "noise2", 0.10): (
        "fig09_scenario4_noise2_10",
        "Figure 9: Scenario 4, Noise 2, 10 % outliers tolerated",
    ),
}


#: Method -> (label, colour, marker) in the sweep figures and tables.
STYLE: dict[str, tuple[str, str, str]] = {
    "sosbox": ("sosbox (LMI-SoS), tolerated = injected", "#1f77b4", "o"),
    "sosbox-fixed": ("sosbox, fixed tolerance", "#17becf", "s"),
    "trilat": ("Trilat", "#d62728", "^"),
    "lm": ("LM (from Trilat)", "#ff7f0e", "v"),
    "occgrid": ("OccGrid (0.5 m cells)", "#2ca02c", "D"),
    "robust-lm": ("robust LM (soft-L1, from sosbox box)", "#9467bd", "P"),
}
#: Noise configuration -> its name in the paper.
NOISE_LABEL = {"none": "No noise", "noise1": "Noise 1", "noise2": "Noise 2"}
