"""Names shared by the run-log writer and reader: topics, frames, metadata and attachment names.

Kept in one place because they are the file format: a log written by one version must be
found by the reader of the next.
"""

from __future__ import annotations

import re

# 3: every edge's message of a step in one record on /network/edges (2: one channel per edge).
# 2: written by the Foxglove SDK; the project's records flat binary (ros1msg schemas), the Foxglove
# channels in protobuf, the drawn paths as an attachment. 1: everything JSON.
FORMAT_VERSION = "3"

WORLD_FRAME = "world"
TF_TOPIC = "/tf"
SCENE_VESSELS_TOPIC = "/scene/vessels"
SCENE_PATHS_TOPIC = "/scene/paths"
FLEET_TOPIC = "/fleet/cooperation"
EDGES_TOPIC = "/network/edges"
EVENTS_TOPIC = "/run/events"
# The achieved real-time factor of a paced run (`--realtime`): wall-clock facts, so never part
# of what the reader returns or of what two runs of one scenario are compared on.
REALTIME_TOPIC = "/run/realtime"

RUN_METADATA = "run"
LAYOUT_METADATA = "layout"
SCENARIO_ATTACHMENT = "scenario.yaml"
SCENARIO_MEDIA_TYPE = "application/yaml"
# The desired paths as drawn on /scene/paths, {vessel id: [[x, y], ...]}: the reader takes them
# from here rather than decoding the scene's protobuf.
PATHS_ATTACHMENT = "paths.json"
PATHS_MEDIA_TYPE = "application/json"

# Vessel ids become parts of topics, frame names and Zenoh keys: keep them to safe characters.
VESSEL_ID_PATTERN = re.compile(r"[A-Za-z0-9_-]+")


def vessel_record_topic(vessel_id: str) -> str:
    return f"/vessels/{vessel_id}/record"


def vessel_frame(vessel_id: str) -> str:
    return f"vessel_{vessel_id}"
