"""URDF text of long revolute chains and deep trees, built in the test (the limits' cases)."""

from __future__ import annotations


def chain_urdf(n: int, branches: int = 1) -> str:
    """A robot of ``branches`` revolute chains of ``n`` joints each from one root link, every
    joint 0.1 m along z of the previous one, axis z."""
    links, joints = ["<link name='root'/>"], []
    for b in range(branches):
        parent = "root"
        for i in range(1, n + 1):
            child = f"b{b}_l{i}"
            links.append(f"<link name='{child}'/>")
            joints.append(f"<joint name='b{b}_j{i}' type='revolute'><parent link='{parent}'/><child link='{child}'/>"
                          "<origin xyz='0 0 0.1' rpy='0 0 0'/><axis xyz='0 0 1'/>"
                          "<limit lower='-3' upper='3' effort='1' velocity='1'/></joint>")
            parent = child
    return "<?xml version='1.0'?>\n<robot name='long'>\n" + "\n".join(links + joints) + "\n</robot>\n"
