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


def two_recordings(tmp_path: Path, bad: bool = False) -> Path:
    """A directory with recordings 000 and 001 (both EP0's tracks) and optionally a broken 002."""
    scene = tmp_path / "scene"
    scene.mkdir()
    (scene / "map.osm").symlink_to(EP0 / "DR_USA_Intersection_EP0.osm")
    for rec in ("000", "001"):
        (scene / f"vehicle_tracks_{rec}.csv").symlink_to(EP0 / "vehicle_tracks_000.csv")
    (scene / "pedestrian_tracks_000.csv").symlink_to(EP0 / "pedestrian_tracks_000.csv")
    if bad:
        text = (EP0 / "vehicle_tracks_000.csv").read_text().splitlines()
        text[5] = text[5].replace(",", ";", 2)
        (scene / "vehicle_tracks_002.csv").write_text("\n".join(text[:50]) + "\n")
    return scene
