"""Protobuf messages of doubles, encoded a block of samples at a time with numpy.

A message whose fields are all ``double`` (or nested messages of doubles), every field always written,
has the same bytes everywhere but the values: a fixed template with 8-byte slots. So a block of B
samples is encoded by one fancy-indexed copy of a (B, n) value matrix into a (B, size) byte matrix,
instead of building B message objects in Python. The timestamp (``google.protobuf.Timestamp``, field 1,
varints) is encoded per sample and prepended. Always writing a zero double is valid proto3: readers
accept explicit default values.

The descriptors (a FileDescriptorSet, the schema data Foxglove reads) come from the same field trees.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2, timestamp_pb2

PACKAGE = "gyromj"
FILE_NAME = "gyromj/signals.proto"

# A field tree: {name: None} for a double, {name: {...}} for a nested message.
FieldTree = dict[str, Any]


def varint(value: int) -> bytes:
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def timestamp_field(t_ns: int) -> bytes:
    """Field 1, a google.protobuf.Timestamp, for a time in ns since the Unix epoch."""
    sec, nsec = divmod(t_ns, 10**9)
    body = b"\x08" + varint(sec) + (b"\x10" + varint(nsec) if nsec else b"")
    return b"\x0a" + varint(len(body)) + body


def _camel(name: str) -> str:
    return "".join(part.capitalize() for part in name.split("_"))


class MessageLayout:
    """One message type: its flat field names (dotted for nested), byte template and slot positions."""

    def __init__(self, name: str, tree: FieldTree):
        self.name = name  # unqualified, e.g. "PlatformState"
        self.full_name = f"{PACKAGE}.{name}"
        self.tree = tree
        self.fields: list[str] = []
        template, slots = self._encode(tree, "", first_number=2)
        self.template = np.frombuffer(template, dtype=np.uint8).copy()
        self.byte_index = (np.array(slots)[:, None] + np.arange(8)[None, :]).ravel()

    def _encode(self, tree: FieldTree, prefix: str, first_number: int) -> tuple[bytes, list[int]]:
        out = bytearray()
        slots: list[int] = []
        for number, (key, sub) in enumerate(tree.items(), start=first_number):
            if sub is None:
                out += varint((number << 3) | 1)  # wire type 1: 64-bit
                slots.append(len(out))
                self.fields.append(prefix + key)
                out += b"\x00" * 8
            else:
                inner, inner_slots = self._encode(sub, f"{prefix}{key}.", first_number=1)
                out += varint((number << 3) | 2)  # wire type 2: length-delimited
                out += varint(len(inner))
                base = len(out)
                slots += [base + s for s in inner_slots]
                out += inner
        return bytes(out), slots

    def encode(self, values: np.ndarray) -> np.ndarray:
        """values: (B, len(fields)) float64 in the order of ``fields`` -> (B, size) uint8 payloads."""
        values = np.ascontiguousarray(values, dtype="<f8")
        out = np.tile(self.template, (values.shape[0], 1))
        out[:, self.byte_index] = values.view(np.uint8).reshape(values.shape[0], -1)
        return out

    def descriptor(self) -> descriptor_pb2.DescriptorProto:
        return _descriptor(self.name, self.tree, top=True)


def _descriptor(name: str, tree: FieldTree, top: bool) -> descriptor_pb2.DescriptorProto:
    msg = descriptor_pb2.DescriptorProto(name=name)
    number = 1
    if top:
        msg.field.add(
            name="timestamp",
            number=1,
            type=descriptor_pb2.FieldDescriptorProto.TYPE_MESSAGE,
            type_name=".google.protobuf.Timestamp",
            label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL,
        )
        number = 2
    for key, sub in tree.items():
        field = msg.field.add(name=key, number=number, label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL)
        if sub is None:
            field.type = descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE
        else:
            nested = _camel(key)
            field.type = descriptor_pb2.FieldDescriptorProto.TYPE_MESSAGE
            field.type_name = nested  # resolved relative to the enclosing message
            msg.nested_type.append(_descriptor(nested, sub, top=False))
        number += 1
    return msg


def file_descriptor_set(layouts: list[MessageLayout]) -> bytes:
    """Schema data for every layout: this package's file plus google/protobuf/timestamp.proto."""
    stamp = descriptor_pb2.FileDescriptorProto()
    timestamp_pb2.DESCRIPTOR.CopyToProto(stamp)
    own = descriptor_pb2.FileDescriptorProto(name=FILE_NAME, package=PACKAGE, syntax="proto3", dependency=[stamp.name])
    for layout in layouts:
        own.message_type.append(layout.descriptor())
    return descriptor_pb2.FileDescriptorSet(file=[stamp, own]).SerializeToString()
