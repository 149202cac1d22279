"""Names shared by the run-log writer and reader: topics, frames, metadata and attachment names.

Kept in one place because they are the file format: a log written by one version must be
found by the reader of the next.
"""

from __future__ import annotations

import re

FORMAT_VERSION = "1"

WORLD_FRAME = "world"
TF_TOPIC = "/tf"
SCENE_VESSELS_TOPIC = "/scene/vessels"
SCENE_PATHS_TOPIC = "/scene/paths"
FLEET_TOPIC = "/fleet/cooperation"
EVENTS_TOPIC = "/run/events"

RUN_METADATA = "run"
LAYOUT_METADATA = "layout"
SCENARIO_ATTACHMENT = "scenario.yaml"
SCENARIO_MEDIA_TYPE = "application/yaml"

# Vessel ids become parts of topics, frame names and Zenoh keys: keep them to safe characters.
VESSEL_ID_PATTERN = re.compile(r"[A-Za-z0-9_-]+")


def vessel_record_topic(vessel_id: str) -> str:
    return f"/vessels/{vessel_id}/record"


def vessel_frame(vessel_id: str) -> str:
    return f"vessel_{vessel_id}"


def edge_topic(source: str, destination: str) -> str:
    return f"/network/edge/{source}/{destination}"
