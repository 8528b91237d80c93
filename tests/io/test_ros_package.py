"""``schemas/fencesctl_msgs`` is a ROS 2 interface package that agrees with its ``.msg`` files."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

from fencesctl.io.schemas import message_definitions, schema_dir, typestore

PACKAGE = schema_dir() / "fencesctl_msgs"
BUILTIN = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
}  # fmt: skip


def _used_packages(text: str) -> set[str]:
    """Packages of the non-builtin field types of a ``.msg`` text."""
    out = set()
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line or "=" in line:  # a constant has a builtin type
            continue
        base = re.sub(r"\[.*\]$", "", line.split()[0]).split("<=")[0]
        if base not in BUILTIN:
            out.add(base.split("/")[0])
    return out


def test_package_xml_declares_an_interface_package() -> None:
    root = ET.parse(PACKAGE / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == PACKAGE.name == "fencesctl_msgs"
    assert {e.text for e in root.findall("buildtool_depend")} == {"ament_cmake", "rosidl_default_generators"}
    assert root.findtext("member_of_group") == "rosidl_interface_packages"
    assert root.findtext("exec_depend") == "rosidl_default_runtime"
    assert root.findtext("export/build_type") == "ament_cmake"
    used = set().union(*(_used_packages(t) for t in message_definitions().values())) - {PACKAGE.name}
    assert {e.text for e in root.findall("depend")} == used == {"std_msgs"}


def test_cmakelists_generates_exactly_the_msg_files() -> None:
    text = (PACKAGE / "CMakeLists.txt").read_text(encoding="utf-8")
    assert re.search(r"project\(\s*fencesctl_msgs\s*\)", text)
    block = re.search(r"rosidl_generate_interfaces\((.*?)\)", text, re.DOTALL)
    assert block is not None
    listed = set(re.findall(r'"(msg/[^"]+\.msg)"', block.group(1)))
    on_disk = {f"msg/{p.name}" for p in (PACKAGE / "msg").glob("*.msg")}
    assert listed == on_disk
    deps = re.search(r"DEPENDENCIES\s+([^)]*)", block.group(1))
    assert deps is not None
    assert set(deps.group(1).split()) == {"std_msgs"}
    for dep in deps.group(1).split():
        assert f"find_package({dep} REQUIRED)" in text


def test_every_msg_file_is_registered() -> None:
    names = {f"fencesctl_msgs/msg/{p.stem}" for p in (PACKAGE / "msg").glob("*.msg")}
    assert names <= set(typestore().fielddefs)
    assert names == set(message_definitions())


def test_field_names_follow_the_rosidl_rules() -> None:
    for name, text in message_definitions().items():
        for raw in text.splitlines():
            line = raw.split("#", 1)[0].strip()
            if not line or "=" in line:
                continue
            field = line.split()[1]
            assert re.fullmatch(r"[a-z][a-z0-9]*(_[a-z0-9]+)*", field), (name, field)
