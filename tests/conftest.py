"""Suite-wide settings: deterministic hypothesis runs and the shared-data location."""
from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci", max_examples=int(os.environ.get("HIERGAME_HYPOTHESIS_EXAMPLES", "60")),
    deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci")

#: ../shared/data relative to the repository root (research-only data, never copied).
SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
EP0 = SHARED_DATA / "interaction" / "DR_USA_Intersection_EP0"


@pytest.fixture
def ep0_dir() -> Path:
    """The real INTERACTION sample; tests using it skip, with the reason, when it is absent."""
    if not EP0.is_dir():
        pytest.skip(f"shared INTERACTION sample not found at {EP0} (read-only test data "
                    f"that lives outside the repository)")
    return EP0
