"""Randomised unloading cells: one cell drawn per sequence, so a verifier meets many cells (issue 21).

graspkit's container simulator (:mod:`graspkit.sim.container`) models one cell: a scanner 0.35-0.5 m
above the floor near the container's axis, rows from -26..-24 deg at 0.45-0.5 deg, 8 mm range noise,
one mix of outcomes. A verifier trained there learns that cell. :class:`CellRanges` widens every
property a second cell may differ in, and :func:`draw_cell` draws one concrete
:class:`~graspkit.sim.container.SimConfig` from them per sequence:

- geometry: container interior width and height, scanner gap to the load face, height above the
  floor and offset beside the axis;
- scan pattern: first-row pitch, last-row pitch (the nodding extent), row spacing, scan-to-scan
  variation of the row count, yaw step;
- sensor: range noise, random and grazing-angle dropouts, mixed pixels, beam divergence;
- load: parcel size ranges;
- outcomes: the mix of success / shifted / dropped / neighbour pulled down / robot moved (drawn
  around the simulator's mix), how far a shifted parcel moves, the share of dropped parcels that
  fall out of view, how often the arm, a shifted neighbour and re-reflections appear.

The ranges are set wide from what unloading cells vary in (the two ISO containers, scanner mounts
from floor level to 1.6 m, nodding patterns of SICK LMS-class scanners, noise of 4-25 mm), not
fitted to any one recorded cell. Each sequence ``k`` draws its cell from ``default_rng([seed, k,
21])``, a stream apart from the one that builds its wall, so a sequence regenerates alone.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from graspkit.sim.container import SimConfig

#: the stream label that keeps the cell draw apart from the sequence's own stream
CELL_STREAM = 21


@dataclass(frozen=True)
class CellRanges:
    """Uniform ranges (low, high) each randomised cell is drawn from (see the module docstring)."""

    interior_width: tuple[float, float] = (2.25, 2.45)
    interior_height: tuple[float, float] = (2.25, 2.70)
    scanner_gap: tuple[float, float] = (1.2, 2.8)
    scanner_height: tuple[float, float] = (0.3, 1.6)
    scanner_lateral: tuple[float, float] = (-0.8, 0.8)
    pitch_first: tuple[float, float] = (-30.0, -6.0)
    pitch_last: tuple[float, float] = (30.0, 68.0)
    pitch_step: tuple[float, float] = (0.35, 0.7)
    nodding: tuple[float, float] = (0.0, 0.25)  # the row count varies by up to this share per scan
    yaw_steps: tuple[float, ...] = (1.0, 1.0, 0.5)  # drawn with equal chance: 1 deg twice as often
    range_sigma_mm: tuple[float, float] = (4.0, 25.0)
    dropout: tuple[float, float] = (0.0005, 0.02)
    grazing_dropout: tuple[float, float] = (0.1, 0.5)
    mixed_pixel_prob: tuple[float, float] = (0.1, 0.5)
    beam_divergence_deg: tuple[float, float] = (0.2, 0.8)
    parcel_small: tuple[float, float] = (0.6, 1.0)  # scale of the simulator's smallest parcel sizes
    parcel_large: tuple[float, float] = (0.8, 1.4)  # scale of its largest ones
    outcome_concentration: float = 20.0  # Dirichlet around the simulator's outcome mix (larger: nearer)
    shift_low: tuple[float, float] = (0.02, 0.05)
    shift_high: tuple[float, float] = (0.12, 0.35)
    p_drop_unseen: tuple[float, float] = (0.0, 0.4)
    p_arm: tuple[float, float] = (0.02, 0.18)  # as `verify simulate --cells randomised` draws it (--p-arm 0.06)
    p_rereflection: tuple[float, float] = (0.02, 0.2)
    p_shifted_neighbour: tuple[float, float] = (0.05, 0.35)

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if name == "yaw_steps":
                if not value or any(v <= 0 for v in value):
                    raise ValueError(f"cell ranges: yaw_steps must be positive degrees, got {value}")
            elif isinstance(value, tuple) and not value[0] <= value[1]:
                raise ValueError(f"cell ranges: {name} must be (low, high) with low <= high, got {value}")
        if self.pitch_first[1] >= self.pitch_last[0]:
            raise ValueError(f"cell ranges: every first-row pitch {self.pitch_first} must lie below every last-row "
                             f"pitch {self.pitch_last}")
        if self.outcome_concentration <= 0:
            raise ValueError(f"cell ranges: outcome_concentration must be > 0, got {self.outcome_concentration}")


def draw_cell(rng: np.random.Generator, ranges: CellRanges = CellRanges(), base: SimConfig = SimConfig()) -> SimConfig:
    """One concrete cell: ``base`` with every ranged property drawn from ``ranges``."""
    u = lambda r: float(rng.uniform(*r))  # noqa: E731
    first, last, step = u(ranges.pitch_first), u(ranges.pitch_last), u(ranges.pitch_step)
    rows_max = max(int(round((last - first) / step)), 2)
    rows_min = max(int(round(rows_max * (1.0 - u(ranges.nodding)))), 2)
    scanner = replace(base.scanner, pitch_start=(first, first), pitch_step=(step, step), rows=(rows_min, rows_max),
                      yaw_step=float(ranges.yaw_steps[int(rng.integers(len(ranges.yaw_steps)))]),
                      range_sigma_mm=u(ranges.range_sigma_mm), dropout=u(ranges.dropout),
                      grazing_dropout=u(ranges.grazing_dropout), mixed_pixel_prob=u(ranges.mixed_pixel_prob),
                      beam_divergence_deg=u(ranges.beam_divergence_deg))
    small, large = u(ranges.parcel_small), u(ranges.parcel_large)

    def sizes(r: tuple[float, float]) -> tuple[float, float]:
        lo, hi = r[0] * small, r[1] * large
        return (lo, max(hi, lo + 0.05))

    mix = rng.dirichlet(ranges.outcome_concentration * np.asarray(base.p_outcome) / sum(base.p_outcome))
    return replace(base, interior=(u(ranges.interior_width), u(ranges.interior_height)),
                   scanner_gap=(g := u(ranges.scanner_gap), g), scanner_height=(h := u(ranges.scanner_height), h),
                   scanner_lateral=(y := u(ranges.scanner_lateral), y),
                   parcel_width=sizes(base.parcel_width), parcel_height=sizes(base.parcel_height),
                   parcel_depth=sizes(base.parcel_depth), p_outcome=tuple(float(p) for p in mix),
                   shift_m=(u(ranges.shift_low), u(ranges.shift_high)), p_drop_unseen=u(ranges.p_drop_unseen),
                   p_arm=u(ranges.p_arm), p_rereflection=u(ranges.p_rereflection),
                   p_shifted_neighbour=u(ranges.p_shifted_neighbour), scanner=scanner)


def cell_of_sequence(index: int, seed: int, ranges: CellRanges = CellRanges(), base: SimConfig = SimConfig()) -> SimConfig:
    """The cell sequence ``index`` of a randomised data set uses (its own stream, see the module)."""
    return draw_cell(np.random.default_rng([seed, index, CELL_STREAM]), ranges, base)


def cell_summary(cfg: SimConfig) -> dict:
    """The drawn properties a reader looks for first (the manifest keeps one per sequence)."""
    sc = cfg.scanner
    r = lambda v: round(float(v), 4)  # noqa: E731
    return {"interior_wh_m": [r(v) for v in cfg.interior or ()], "scanner_gap_m": r(cfg.scanner_gap[0]),
            "scanner_height_m": r(cfg.scanner_height[0]), "scanner_lateral_m": r(cfg.scanner_lateral[0]),
            "pitch_first_deg": r(sc.pitch_start[0]), "pitch_step_deg": r(sc.pitch_step[0]), "rows": list(sc.rows),
            "yaw_step_deg": r(sc.yaw_step), "range_sigma_mm": r(sc.range_sigma_mm), "dropout": r(sc.dropout),
            "p_outcome": [r(v) for v in cfg.p_outcome], "p_drop_unseen": r(cfg.p_drop_unseen)}


__all__ = ["CELL_STREAM", "CellRanges", "cell_of_sequence", "cell_summary", "draw_cell"]
