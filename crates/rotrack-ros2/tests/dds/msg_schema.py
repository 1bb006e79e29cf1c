"""ROS 2 message definitions as field lists: parsed from ros2msg schema text (an MCAP
channel's schema) or from a ros2_types declaration, both as [(type, name)] with types spelled
`pkg/Name`, `float64[9]`, `uint8[]`, `string`."""

import re

from cyclonedds.idl import IdlStruct
from cyclonedds.idl._type_helper import get_type_hints
from cyclonedds.idl.types import array, sequence

_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
               "int32", "uint32", "int64", "uint64", "string", "wstring"}


def norm_type(t, pkg):
    m = re.fullmatch(r"([^\[\]]+)(\[[^\]]*\])?", t)
    base, arr = m.group(1), m.group(2) or ""
    base = re.sub(r"<=\d+$", "", base)  # bounded strings
    if base not in _PRIMITIVES:
        parts = base.split("/")
        if len(parts) == 1:
            base = "std_msgs/Header" if base == "Header" else f"{pkg}/{base}"
        else:
            base = f"{parts[0]}/{parts[-1]}"
    return base + arr


def parse_ros2msg(text, top):
    """ros2msg schema text -> {"pkg/Name": [(type, field)]} for the top type and every MSG:."""
    sections = re.split(r"^=+\s*$", text, flags=re.M)
    out = {}
    for i, sec in enumerate(sections):
        lines = [l.split("#", 1)[0].strip() for l in sec.splitlines()]
        lines = [l for l in lines if l]
        if i == 0:
            name = top
        else:
            assert lines[0].startswith("MSG: "), sec
            name = lines.pop(0)[5:].strip()
        pkg = name.split("/")[0]
        name = f"{pkg}/{name.split('/')[-1]}"
        fields = []
        for l in lines:
            tokens = l.split()
            if "=" in tokens[1] or (len(tokens) > 2 and tokens[2].startswith("=")):
                continue  # a constant
            fields.append((norm_type(tokens[0], pkg), tokens[1]))
        out[name] = fields
    return out


def ros_name_of_class(cls):
    pkg, _, _, name = cls.__idl_typename__.split("::")
    return f"{pkg}/{name.rstrip('_')}"


def _ros_type_of_hint(hint):
    if isinstance(hint, type) and issubclass(hint, IdlStruct):
        return ros_name_of_class(hint)
    if hint is str:
        return "string"
    if hint is bool:
        return "bool"
    meta = getattr(hint, "__metadata__", None)
    assert meta, f"unsupported field type {hint!r}"
    m = meta[0]
    if isinstance(m, str):
        return m
    if isinstance(m, array):
        return f"{_ros_type_of_hint(m.subtype)}[{m.length}]"
    if isinstance(m, sequence):
        bound = f"<={m.max_length}" if m.max_length else ""
        return f"{_ros_type_of_hint(m.subtype)}[{bound}]"
    raise AssertionError(f"unsupported field type {hint!r}")


def declared_fields(cls):
    return [(_ros_type_of_hint(t), n) for n, t in get_type_hints(cls, include_extras=True).items()]
