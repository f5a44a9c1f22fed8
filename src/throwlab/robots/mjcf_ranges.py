"""The robots' joint ranges read from their MJCF with the standard library (no MuJoCo), for code
that must not import it: the deploy contract checks an export's joint limits against them.

Reads ``<joint range>`` with MJCF's default classes (nested ``<default class>``, a body's
``childclass``, a joint's ``class``) in radians, as the shipped models declare
(``<compiler angle="radian">``). Tested equal to MuJoCo's compiled ranges.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET

from throwlab.robots.specs import get_robot_spec


def _defaults(root: ET.Element) -> dict[str, dict[str, str]]:
    """Class name → the joint attributes it gives (inherited down nested defaults); "main" the top's."""
    out: dict[str, dict[str, str]] = {}

    def walk(el: ET.Element, inherited: dict[str, str], name: str) -> None:
        attrs = dict(inherited)
        joint = el.find("joint")
        if joint is not None:
            attrs.update(joint.attrib)
        out[name] = attrs
        for child in el.findall("default"):
            walk(child, attrs, child.get("class", name))

    for top in root.findall("default"):
        walk(top, {}, "main")
    return out


def ranges_from_mjcf(xml_text: str) -> dict[str, tuple[float, float]]:
    """Named joints' ``range`` (rad) of an MJCF document; joints without one are left out."""
    root = ET.fromstring(xml_text)
    compiler = root.find("compiler")
    if compiler is None or compiler.get("angle") != "radian":
        raise ValueError('the MJCF must declare <compiler angle="radian">')
    defaults = _defaults(root)
    out: dict[str, tuple[float, float]] = {}

    def walk(el: ET.Element, cls: str) -> None:
        cls = el.get("childclass", cls)
        for joint in el.findall("joint"):
            attrs = {**defaults.get(joint.get("class", cls), defaults.get("main", {})), **joint.attrib}
            if "name" in joint.attrib and "range" in attrs:
                lo, hi = (float(v) for v in attrs["range"].split())
                out[joint.attrib["name"]] = (lo, hi)
        for body in el.findall("body"):
            walk(body, cls)

    for world in root.findall("worldbody"):
        walk(world, "main")
    return out


@functools.lru_cache(maxsize=8)
def joint_ranges(robot: str) -> dict[str, tuple[float, float]]:
    """Range (rad) of each of ``robot``'s actuated joints, from its MJCF."""
    spec = get_robot_spec(robot)
    with open(spec.mjcf_path, encoding="utf-8") as f:
        ranges = ranges_from_mjcf(f.read())
    return {j: ranges[j] for j in spec.actuated_joints}
