"""``mlg info``: the model in words (``report.info.model_summary``), after the values as read."""
from __future__ import annotations

from dataclasses import dataclass

from .gear_source import GearSource, load_gear


@dataclass(frozen=True)
class InfoJob:
    source: GearSource


def run(job: InfoJob) -> None:
    from ..report.info import model_summary
    loaded = load_gear(job.source)
    if loaded.values_read:                         # the values as read, in their units, first
        print(loaded.values_read)
    print(model_summary(loaded.gear, loaded.p))
