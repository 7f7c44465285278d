"""The figure sections of the report, in order (each a :data:`SectionBuilder`)."""

from __future__ import annotations

from collections.abc import Sequence

from analysis.report.document import SectionBuilder

SECTIONS: Sequence[SectionBuilder] = ()
