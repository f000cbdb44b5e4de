"""Regenerate the shipped meshes: `python worlds/meshes/make_meshes.py` (from the repository root).

Each OBJ has UV coordinates in metres (see simnav.sim.meshes), is made of closed boxes, and has its origin at
the centre of its footprint on the ground (z = 0), so a YAML scene places it with `position: [x, y]`.
"""

from pathlib import Path

from simnav.sim.meshes import shelf_mesh, table_mesh, write_obj

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    write_obj(HERE / "shelf.obj", shelf_mesh(width_m=2.4, depth_m=0.6, height_m=2.0, levels=4))
    write_obj(HERE / "table.obj", table_mesh(width_m=2.4, depth_m=1.0, height_m=0.74))
