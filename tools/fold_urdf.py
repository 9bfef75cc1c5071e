"""Fold the fixed-joint links of the reference A1 URDF into their parents.

Writes the project's model file: 13 links, 12 revolute joints, collision
primitives only (no meshes), masses and inertias combined exactly (parallel
axis theorem), joint limits and efforts kept.

    python tools/fold_urdf.py ../shared/reference/a1.urdf rust/core/assets/a1.urdf
"""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET

import numpy as np


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def vec(text: str | None) -> np.ndarray:
    return np.array([float(v) for v in (text or "0 0 0").split()])


def origin_of(el: ET.Element | None) -> tuple[np.ndarray, np.ndarray]:
    if el is None:
        return np.zeros(3), np.zeros(3)
    return vec(el.get("xyz")), vec(el.get("rpy"))


def inertial_of(link: ET.Element) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, centre of mass, inertia about the com in link axes)."""
    inertial = link.find("inertial")
    mass = float(inertial.find("mass").get("value"))
    xyz, rpy = origin_of(inertial.find("origin"))
    i = inertial.find("inertia").attrib
    tensor = np.array(
        [
            [float(i["ixx"]), float(i["ixy"]), float(i["ixz"])],
            [float(i["ixy"]), float(i["iyy"]), float(i["iyz"])],
            [float(i["ixz"]), float(i["iyz"]), float(i["izz"])],
        ]
    )
    rot = rpy_matrix(rpy)
    return mass, xyz, rot @ tensor @ rot.T


def combine(parts: list[tuple[float, np.ndarray, np.ndarray]]) -> tuple[float, np.ndarray, np.ndarray]:
    mass = sum(m for m, _, _ in parts)
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, tensor in parts:
        d = c - com
        inertia += tensor + m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def fmt(values) -> str:
    return " ".join(f"{float(v):.12g}" for v in values)


def fold(src: str) -> ET.Element:
    tree = ET.parse(src).getroot()
    links = {link.get("name"): link for link in tree.findall("link")}
    joints = tree.findall("joint")
    fixed = [j for j in joints if j.get("type") == "fixed"]
    moving = [j for j in joints if j.get("type") != "fixed"]
    # child -> (parent, offset) for fixed joints; rotations are all identity here.
    absorbed: dict[str, list[tuple[str, np.ndarray]]] = {}
    for j in fixed:
        xyz, rpy = origin_of(j.find("origin"))
        assert np.allclose(rpy, 0.0), "fixed joints with rotation are not folded"
        absorbed.setdefault(j.find("parent").get("link"), []).append((j.find("child").get("link"), xyz))
    folded = {c for kids in absorbed.values() for c, _ in kids}

    robot = ET.Element("robot", name="a1")
    robot.append(ET.Comment(" Unitree A1, fixed-joint links folded into their parents (tools/fold_urdf.py) "))
    for name, link in links.items():
        if name in folded:
            continue
        parts = [inertial_of(link)]
        collisions = [(c, np.zeros(3)) for c in link.findall("collision")]
        for child, offset in absorbed.get(name, []):
            m, c, tensor = inertial_of(links[child])
            parts.append((m, c + offset, tensor))
            if child != "imu_link":  # the IMU's 1 mm box is not geometry
                collisions += [(c, offset) for c in links[child].findall("collision")]
        mass, com, inertia = combine(parts)
        out = ET.SubElement(robot, "link", name=name)
        inertial = ET.SubElement(out, "inertial")
        ET.SubElement(inertial, "origin", xyz=fmt(com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=f"{mass:.12g}")
        ET.SubElement(
            inertial,
            "inertia",
            ixx=f"{inertia[0, 0]:.12g}",
            ixy=f"{inertia[0, 1]:.12g}",
            ixz=f"{inertia[0, 2]:.12g}",
            iyy=f"{inertia[1, 1]:.12g}",
            iyz=f"{inertia[1, 2]:.12g}",
            izz=f"{inertia[2, 2]:.12g}",
        )
        for collision, offset in collisions:
            xyz, rpy = origin_of(collision.find("origin"))
            col = ET.SubElement(out, "collision")
            ET.SubElement(col, "origin", xyz=fmt(xyz + offset), rpy=fmt(rpy))
            geometry = ET.SubElement(col, "geometry")
            geometry.append(collision.find("geometry")[0])
    for j in moving:
        out = ET.SubElement(robot, "joint", name=j.get("name"), type=j.get("type"))
        xyz, rpy = origin_of(j.find("origin"))
        ET.SubElement(out, "origin", xyz=fmt(xyz), rpy=fmt(rpy))
        ET.SubElement(out, "parent", link=j.find("parent").get("link"))
        ET.SubElement(out, "child", link=j.find("child").get("link"))
        ET.SubElement(out, "axis", xyz=j.find("axis").get("xyz"))
        limit = j.find("limit").attrib
        ET.SubElement(out, "limit", **{k: limit[k] for k in ("effort", "lower", "upper", "velocity")})
    ET.indent(robot)
    return robot


if __name__ == "__main__":
    src, dst = sys.argv[1:3]
    ET.ElementTree(fold(src)).write(dst, xml_declaration=True, encoding="utf-8")
    print(f"wrote {dst}")
