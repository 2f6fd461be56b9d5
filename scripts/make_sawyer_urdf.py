"""Write ``src/swell/robots/library/sawyer.urdf`` from the published Sawyer figures.

Developer tool, not used at run time: swell ships the URDF this script writes. Input is the
figures file (``../shared/robots/sawyer.toml`` by default), transcribed from the public
``sawyer_description``; masses and torque limits agree with Table 6.1 of the thesis.

    python scripts/make_sawyer_urdf.py [FIGURES.toml]
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_FIGURES = ROOT.parent / "shared" / "robots" / "sawyer.toml"
OUT = ROOT / "src" / "swell" / "robots" / "library" / "sawyer.urdf"


def _vec(values: list[float]) -> str:
    return " ".join(f"{v:.10g}" for v in values)


def _inertial(mass: float, com: list[float], inertia: dict[str, float]) -> str:
    i = inertia
    return (
        "    <inertial>\n"
        f'      <origin xyz="{_vec(com)}" rpy="0 0 0"/>\n'
        f'      <mass value="{mass:.10g}"/>\n'
        f'      <inertia ixx="{i["ixx"]:.10g}" ixy="{i["ixy"]:.10g}" ixz="{i["ixz"]:.10g}" '
        f'iyy="{i["iyy"]:.10g}" iyz="{i["iyz"]:.10g}" izz="{i["izz"]:.10g}"/>\n'
        "    </inertial>\n"
    )


def main(figures_path: Path) -> None:
    fig = tomllib.loads(figures_path.read_text())
    base = fig["base_link"]
    parts = [
        '<?xml version="1.0"?>',
        "<!-- Rethink Robotics Sawyer (right arm), written by scripts/make_sawyer_urdf.py from",
        "     the published sawyer_description figures. Masses and torque limits agree with",
        "     Table 6.1 of the thesis. Kinematics and dynamics only (no meshes). -->",
        f'<robot name="{fig["name"]}">',
        f'  <link name="{base["name"]}">',
        _inertial(base["mass"], base["com"], base["inertia"]).rstrip("\n"),
        "  </link>",
    ]
    for joint in fig["joints"]:
        parts += [
            f'  <joint name="{joint["name"]}" type="revolute">',
            f'    <parent link="{joint["parent"]}"/>',
            f'    <child link="{joint["child"]}"/>',
            f'    <origin xyz="{_vec(joint["xyz"])}" rpy="{_vec(joint["rpy"])}"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{joint["lower"]}" upper="{joint["upper"]}" '
            f'velocity="{joint["velocity"]}" effort="{joint["effort"]}"/>',
            "  </joint>",
            f'  <link name="{joint["child"]}">',
            _inertial(joint["child_mass"], joint["child_com"], joint["child_inertia"]).rstrip("\n"),
            "  </link>",
        ]
    ee = fig["end_effector_frame"]
    parts += [
        f'  <joint name="{ee["name"]}_joint" type="fixed">',
        f'    <parent link="{ee["parent"]}"/>',
        f'    <child link="{ee["name"]}"/>',
        f'    <origin xyz="{_vec(ee["xyz"])}" rpy="{_vec(ee["rpy"])}"/>',
        "  </joint>",
        f'  <link name="{ee["name"]}"/>',
        "</robot>",
        "",
    ]
    OUT.write_text("\n".join(parts))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_FIGURES)
