"""Where the research-only shared test data lives (read in place, never copied here)."""
from __future__ import annotations

from pathlib import Path

import pytest

#: ../shared/data relative to the repository root.
SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
EP0 = SHARED_DATA / "interaction" / "DR_USA_Intersection_EP0"
EP0_MAP = EP0 / "DR_USA_Intersection_EP0.osm"
MISSING = (f"shared INTERACTION sample not found at {EP0} (research-only test data that lives "
           f"outside the repository)")


def require_ep0() -> Path:
    """The EP0 directory, or skip the calling test with the reason when it is absent."""
    if not EP0.is_dir():
        pytest.skip(MISSING)
    return EP0
