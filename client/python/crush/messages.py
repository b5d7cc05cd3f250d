"""Protobuf messages of crush.v1 as plain Python values.

`to_python(message)` gives a dict keyed by the proto's field names (snake_case, as in
proto/crush/v1/*.proto): numbers stay numbers (64-bit integers are ints, not the strings of the
JSON mapping), enums are their names ("SUCCEEDED"), repeated fields are lists and messages are
dicts. An `optional` field that is not set is None (a sample's plate_force while the bed is
prepared); of a oneof only the member that is set appears.
"""
from google.protobuf import descriptor


def to_python(message):
    out = {}
    for field in message.DESCRIPTOR.fields:
        in_oneof = field.containing_oneof is not None and not _is_synthetic(field)
        has_presence = field.label != descriptor.FieldDescriptor.LABEL_REPEATED and (
            field.type == descriptor.FieldDescriptor.TYPE_MESSAGE or
            field.containing_oneof is not None)
        if has_presence and not message.HasField(field.name):
            if not in_oneof:
                out[field.name] = None
            continue
        value = getattr(message, field.name)
        if field.label == descriptor.FieldDescriptor.LABEL_REPEATED:
            out[field.name] = [_value(field, v) for v in value]
        else:
            out[field.name] = _value(field, value)
    return out


def _is_synthetic(field):
    """proto3 `optional` is a oneof of one field, named after it with a leading underscore."""
    oneof = field.containing_oneof
    return oneof is not None and len(oneof.fields) == 1 and oneof.name == "_" + field.name


def _value(field, value):
    if field.type == descriptor.FieldDescriptor.TYPE_MESSAGE:
        return to_python(value)
    if field.type == descriptor.FieldDescriptor.TYPE_ENUM:
        names = field.enum_type.values_by_number
        return names[value].name if value in names else value
    return value
