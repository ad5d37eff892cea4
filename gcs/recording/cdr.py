"""ROS 2 CDR encoding of flat messages made of arrays (the binary channels of a session recording).

A message here is a fixed list of fields, each an unbounded array (`float64[]`, `float32[]`,
`int32[]`, `uint8[]` or `string[]`), written as ROS 2 writes it: the 4-byte encapsulation header of
little-endian plain CDR (`00 01 00 00`), then per field a `uint32` element count and the
elements, each aligned to its own size counted from the end of the header (a `string` is a
`uint32` length including the NUL, the UTF-8 bytes and the NUL). The schema of a channel is
the same fields as `ros2msg` text (`MessageDefinition.text`), so any MCAP tool with a ROS 2
decoder (Foxglove, `mcap-ros2-support`) reads the channel without our code, and numpy writes
and reads every numeric array in one piece, with no per-value Python work.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

ENCAPSULATION = b"\x00\x01\x00\x00"
"""CDR_LE: plain CDR, little endian (what ROS 2 writes)."""
_DTYPES: dict[str, np.dtype[Any]] = {
    "float64": np.dtype("<f8"), "float32": np.dtype("<f4"), "int32": np.dtype("<i4"), "uint8": np.dtype("u1"),
}
_COUNT = np.dtype("<u4")


@dataclass(frozen=True)
class MessageDefinition:
    """One message type: `name` (ROS style, `package/msg/Type`) and its fields in order.

    Attributes:
        name: schema name written to the file.
        fields: (field name, element type, comment) with element type one of float64, float32, int32, uint8,
            string.
        description: a comment line at the top of the schema text.
    """

    name: str
    fields: tuple[tuple[str, str, str], ...]
    description: str

    def __post_init__(self) -> None:
        for field_name, kind, _ in self.fields:
            if kind != "string" and kind not in _DTYPES:
                raise ValueError(f"{self.name}.{field_name}: element type {kind!r} is not one of "
                                 f"{', '.join([*_DTYPES, 'string'])}")

    @property
    def text(self) -> str:
        """The `ros2msg` schema text."""
        lines = [f"# {self.description}"]
        lines += [f"{kind}[] {field_name}  # {comment}" for field_name, kind, comment in self.fields]
        return "\n".join(lines) + "\n"


def dtype_of(kind: str) -> np.dtype[Any]:
    """The numpy dtype of a numeric element type (float64, float32, int32, uint8)."""
    return _DTYPES[kind]


def _padding(offset: int, alignment: int) -> int:
    return -offset % alignment


def encode_strings(values: Sequence[str]) -> bytes:
    """The bytes of a `string[]` field (a field starts 4-aligned, so these can be made once and reused)."""
    parts = [np.array([len(values)], dtype=_COUNT).tobytes()]
    offset = 4
    for value in values:
        raw = value.encode()
        pad = _padding(offset, 4)
        parts.append(b"\x00" * pad + np.array([len(raw) + 1], dtype=_COUNT).tobytes() + raw + b"\x00")
        offset += pad + 4 + len(raw) + 1
    return b"".join(parts)


def encode(definition: MessageDefinition, values: Mapping[str, Any]) -> bytes:
    """The message's bytes; numeric fields are flattened (row-major), `string[]` fields are str sequences or
    bytes from `encode_strings`."""
    parts = [ENCAPSULATION]
    offset = 0
    for field_name, kind, _ in definition.fields:
        value = values[field_name]
        pad = _padding(offset, 4)
        if pad:
            parts.append(b"\x00" * pad)
            offset += pad
        if kind == "string":
            raw = value if isinstance(value, bytes) else encode_strings(value)
            parts.append(raw)
            offset += len(raw)
            continue
        array = np.ascontiguousarray(value, dtype=_DTYPES[kind]).reshape(-1)
        parts.append(np.array([array.size], dtype=_COUNT).tobytes())
        offset += 4
        pad = _padding(offset, array.itemsize) if array.size else 0  # no alignment for an empty array
        if pad:
            parts.append(b"\x00" * pad)
            offset += pad
        data = array.tobytes()
        parts.append(data)
        offset += len(data)
    return b"".join(parts)


def decode(definition: MessageDefinition, data: bytes) -> dict[str, Any]:
    """Field name -> 1-D numpy array (numeric fields, read-only views of `data`) or list of str."""
    if data[:4] != ENCAPSULATION:
        raise ValueError(f"{definition.name}: not little-endian plain CDR (header {data[:4].hex()})")
    body = memoryview(data)[4:]
    offset = 0
    result: dict[str, Any] = {}
    for field_name, kind, _ in definition.fields:
        offset += _padding(offset, 4)
        count = int(np.frombuffer(body, dtype=_COUNT, count=1, offset=offset)[0])
        offset += 4
        if kind == "string":
            strings = []
            for _ in range(count):
                offset += _padding(offset, 4)
                length = int(np.frombuffer(body, dtype=_COUNT, count=1, offset=offset)[0])
                offset += 4
                strings.append(bytes(body[offset:offset + length - 1]).decode())
                offset += length
            result[field_name] = strings
            continue
        dtype = _DTYPES[kind]
        offset += _padding(offset, dtype.itemsize) if count else 0
        result[field_name] = np.frombuffer(body, dtype=dtype, count=count, offset=offset)
        offset += count * dtype.itemsize
    return result
