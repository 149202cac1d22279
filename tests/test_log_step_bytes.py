"""The C bytes of a logged step (cosim/log/_step.c): /tf exactly as the Foxglove SDK's own
encoder writes the same transforms, and the records as the head, the values and their norms.

The reference for /tf is the SDK's typed classes (`FrameTransforms(...).encode()`), built
here for each case: zero and negative-zero numbers (which protobuf leaves out), times with no
seconds or no nanoseconds, frame names long enough for a two-byte length, poses that are not
finite (left out of the step)."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3

from cosim.log._step import StepBytes

# A record of 7 values: x, y, psi, a 2-vector, a 2-vector; norms of both vectors.
RECORD = 7
POSE = (0, 1, 2)
NORMS = ((3, 2), (5, 2))


def sdk_transforms(sec: int, nsec: int, parent: str, children: list[str], values: np.ndarray) -> bytes:
    stamp = Timestamp(sec=sec, nsec=nsec)
    transforms = []
    for child, row in zip(children, values.reshape(-1, RECORD)):
        x, y, psi = (float(row[k]) for k in POSE)
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(psi):
            transforms.append(FrameTransform(
                timestamp=stamp, parent_frame_id=parent, child_frame_id=child, translation=Vector3(x=x, y=y),
                rotation=Quaternion(z=math.sin(0.5 * psi), w=math.cos(0.5 * psi)),
            ))
    return FrameTransforms(transforms=transforms).encode()


def step_bytes(children: list[str], parent: str = "world") -> StepBytes:
    return StepBytes(vessels=len(children), record_length=RECORD, norms=NORMS, pose=POSE, parent=parent.encode(),
                     children=tuple(child.encode() for child in children))


@pytest.mark.parametrize("seed", range(20))
def test_transforms_are_the_sdk_encoding_of_random_poses(seed):
    rng = np.random.default_rng(seed)
    children = [f"vessel_v{k}" for k in range(1, 1 + int(rng.integers(1, 12)))]
    values = rng.normal(scale=10.0 ** rng.integers(-3, 6), size=len(children) * RECORD)
    sec, nsec = int(rng.integers(0, 2**32)), int(rng.integers(0, 1_000_000_000))
    assert step_bytes(children).transforms(sec, nsec, values) == sdk_transforms(sec, nsec, "world", children, values)


@pytest.mark.parametrize("sec, nsec", [(0, 0), (0, 100_000_000), (7, 0), (127, 127), (128, 128), (2**32 - 1, 999_999_999)])
@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (-0.0, -0.0, -0.0), (0.0, 3.5, 0.0), (-2.0, 0.0, math.pi), (1.0, -1.0, -3.0)])
def test_transforms_leave_out_what_protobuf_leaves_out(sec, nsec, pose):
    values = np.zeros(RECORD)
    values[list(POSE)] = pose
    children = ["vessel_a"]
    assert step_bytes(children).transforms(sec, nsec, values) == sdk_transforms(sec, nsec, "world", children, values)


def test_long_and_empty_frame_names_are_encoded_as_the_sdk_does():
    children = ["v" * 200, "", "vessel_ü"]
    values = np.arange(len(children) * RECORD, dtype=float) + 0.25
    for parent in ("world", "", "w" * 300):
        assert step_bytes(children, parent).transforms(5, 6, values) == sdk_transforms(5, 6, parent, children, values)


def test_a_pose_that_is_not_finite_leaves_its_vessel_out():
    children = ["vessel_a", "vessel_b", "vessel_c", "vessel_d"]
    values = np.ones(len(children) * RECORD)
    values[RECORD * 1 + 0] = math.nan
    values[RECORD * 2 + 2] = math.inf
    encoded = step_bytes(children).transforms(1, 2, values)
    assert encoded == sdk_transforms(1, 2, "world", children, values)
    assert b"vessel_a" in encoded and b"vessel_d" in encoded and b"vessel_b" not in encoded and b"vessel_c" not in encoded
    values[:] = math.nan
    assert step_bytes(children).transforms(1, 2, values) == b""


def test_records_are_the_head_the_values_and_their_norms():
    rng = np.random.default_rng(3)
    values = rng.normal(size=3 * RECORD)
    values[RECORD + 3 : RECORD + 5] = (3e200, 4e200)  # a norm past the float range is inf, not an error
    head = struct.pack("<qd", 42, 4.2)
    records = step_bytes(["a", "b", "c"]).records(head, values)
    assert len(records) == 3
    for row, record in zip(values.reshape(-1, RECORD), records):
        assert record[:16] == head
        assert record[16 : 16 + 8 * RECORD] == row.astype("<f8").tobytes()
        norms = struct.unpack("<2d", record[16 + 8 * RECORD :])
        for (offset, length), norm in zip(NORMS, norms):
            vector = row[offset : offset + length]
            a, b = float(vector[0]), float(vector[1])
            squares = a * a + b * b
            assert norm == (math.sqrt(squares) if math.isfinite(squares) else math.inf)


def test_values_of_another_size_or_type_are_refused_by_name():
    encoder = step_bytes(["a", "b"])
    with pytest.raises(ValueError, match=r"values: expected 14 contiguous float64 \(2 vessels of 7\), got 104 bytes"):
        encoder.records(b"", np.zeros(13))
    with pytest.raises(ValueError, match=r"values: expected 14 contiguous float64 .* of format f"):
        encoder.transforms(0, 0, np.zeros(14, dtype=np.float32))
    with pytest.raises(ValueError, match="contiguous"):
        encoder.records(b"", np.zeros(28)[::2])
    for sec, nsec in ((0, 1_000_000_000), (2**32, 0)):
        with pytest.raises(ValueError, match="is not a Foxglove timestamp"):
            encoder.transforms(sec, nsec, np.zeros(14))


@pytest.mark.parametrize("pose, norms, message", [
    ((0, 1, 7), NORMS, "a pose value at 7 .* outside a record of 7 values"),
    (POSE, ((6, 2),), "a norm's vector at 6 \\(length 2\\) is outside a record of 7 values"),
    (POSE, ((3, 0),), "each norm is \\(offset, length >= 1\\)"),
])
def test_a_layout_outside_the_record_is_refused(pose, norms, message):
    with pytest.raises(ValueError, match=message):
        StepBytes(vessels=1, record_length=RECORD, norms=norms, pose=pose, parent=b"world", children=(b"a",))
