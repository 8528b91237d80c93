"""Message and table schemas, loaded from the repository's ``schemas/`` folder.

``schemas/`` is the single source of truth: the ROS 2 ``.msg`` files are registered into a
rosbags typestore here, and the Parquet table definitions are read from its JSON files.
In a wheel the folder ships as ``fencesctl/_schemas``; in a source checkout it is found
next to the package.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from fencesctl.core.errors import SchemaError

FENCES_MSGTYPE = "fencesctl_msgs/msg/Fences"
MULTI_ECHO_MSGTYPE = "fencesctl_msgs/msg/MultiEchoRange"
GROUND_TRUTH_MSGTYPE = "fencesctl_msgs/msg/GroundTruth"


def schema_dir() -> Path:
    """Folder holding ``fencesctl_msgs/`` and ``tables/``."""
    here = Path(__file__).resolve().parent.parent
    for candidate in (here / "_schemas", here.parent / "schemas"):
        if (candidate / "fencesctl_msgs").is_dir():
            return candidate
    msg = f"schemas folder not found next to {here} (looked for _schemas/ and ../schemas/)"
    raise SchemaError(msg)


def message_definitions() -> dict[str, str]:
    """``{msgtype: .msg text}`` for every message under ``schemas/``."""
    out: dict[str, str] = {}
    root = schema_dir()
    for path in sorted(root.glob("*/msg/*.msg")):
        out[f"{path.parent.parent.name}/msg/{path.stem}"] = path.read_text(encoding="utf-8")
    return out


@functools.cache
def typestore() -> Typestore:
    """A ROS 2 (Humble) typestore with fencesctl's own messages registered.

    Raises:
        SchemaError: if a ``.msg`` file does not parse.
    """
    store = get_typestore(Stores.ROS2_HUMBLE)
    types: dict[str, Any] = {}
    for name, text in message_definitions().items():
        try:
            types.update(get_types_from_msg(text, name))
        except Exception as err:  # rosbags raises several parser errors
            msg = f"schemas: cannot parse message definition {name}: {err}"
            raise SchemaError(msg) from err
    store.register(types)
    return store


@functools.cache
def ros1_typestore() -> Typestore:
    """A ROS 1 (Noetic) typestore with fencesctl's own messages and ``tf2_msgs/TFMessage`` registered.

    rosbags' Noetic store lacks ``tf2_msgs``; its one-line standard definition is added so
    that ROS 1 bags with ``/tf`` can be written and read.
    """
    store = get_typestore(Stores.ROS1_NOETIC)
    types: dict[str, Any] = {}
    for name, text in message_definitions().items():
        types.update(get_types_from_msg(text, name))
    if "tf2_msgs/msg/TFMessage" not in store.fielddefs:
        types.update(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    store.register(types)
    return store


@functools.cache
def table_definition(name: str) -> dict[str, Any]:
    """The JSON definition of table ``name`` (``vertices`` | ``contours``).

    Raises:
        SchemaError: if the table is unknown or its file is malformed.
    """
    path = schema_dir() / "tables" / f"{name}.json"
    try:
        data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as err:
        msg = f"schemas: no table named {name!r} ({path})"
        raise SchemaError(msg) from err
    except json.JSONDecodeError as err:
        msg = f"schemas: {path}: invalid JSON: {err}"
        raise SchemaError(msg) from err
    if not isinstance(data.get("schema_version"), int) or not isinstance(data.get("columns"), list):
        msg = f"schemas: {path}: needs an integer 'schema_version' and a 'columns' list"
        raise SchemaError(msg)
    return data
