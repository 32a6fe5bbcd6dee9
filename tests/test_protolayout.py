"""The block encoder against protobuf's own decoder."""

from __future__ import annotations

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from gyromj.protolayout import MessageLayout, file_descriptor_set, timestamp_field, varint

TREE = {"a": None, "nested": {"x": None, "y": None}, **{f"f{i}": None for i in range(20)}, "last": {"z": None}}


def decoder(layout: MessageLayout):
    pool = descriptor_pool.DescriptorPool()
    for fd in descriptor_pb2.FileDescriptorSet.FromString(file_descriptor_set([layout])).file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(layout.full_name))


def test_block_encoding_decodes_to_the_same_values(rng):
    layout = MessageLayout("Example", TREE)  # more than 15 fields: two-byte tags too
    cls = decoder(layout)
    values = rng.normal(size=(5, len(layout.fields)))
    values[0, :] = 0.0  # explicit zeros are valid proto3
    values[1, 3] = -np.inf
    payloads = layout.encode(values)
    for i, t_ns in enumerate([0, 1, 999_999_999, 1_262_304_000_123_456_789, 2**40]):
        msg = cls.FromString(timestamp_field(t_ns) + payloads[i].tobytes())
        assert msg.timestamp.seconds * 10**9 + msg.timestamp.nanos == t_ns
        decoded = [msg.a, msg.nested.x, msg.nested.y, *(getattr(msg, f"f{k}") for k in range(20)), msg.last.z]
        assert layout.fields[:3] == ["a", "nested.x", "nested.y"] and layout.fields[-1] == "last.z"
        np.testing.assert_array_equal(decoded, values[i])


def test_varint():
    assert varint(0) == b"\x00" and varint(1) == b"\x01" and varint(300) == b"\xac\x02"
