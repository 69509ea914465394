#!/usr/bin/env python3
"""Renders OBJ files side by side with scripts/render_objs.py, showing point clouds as tiny tetrahedra.

scripts/render_objs.py renders meshes; a vertex-only OBJ would show nothing. This helper writes a
temporary copy of every input: a point cloud becomes one small tetrahedron per point (4 vertices,
4 faces, edge about `--size` times the cloud's bounding-box diagonal); a mesh is copied as it is.
Every copy is moved and scaled to unit height so that a 0.18-unit scan and a 2-unit horse show at the
same size, and `--axes` can permute the axes first (render_objs.py expects y up, a side view along
x). Then it runs Blender:

  python3 examples/pointcloud/render_points.py OUT.png [--axes -x,z,y] [--size 0.004] [--width 1600]
          [--colors r:g:b,...] A.obj B.obj ...

`--axes -x,z,y` applies to every input whose name is followed by `@`, e.g. `cloud.obj@`: new x = -x,
new y = z, new z = y, which turns the Cyberware scan (z up, head at +y) into the gallop's frame (y up,
head at +z). Needs Blender (`blender` on PATH or $BLENDER).
"""
import argparse
import math
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
RENDER = os.path.join(HERE, "..", "..", "scripts", "render_objs.py")


def read_obj(path):
    vertices, faces = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                vertices.append([float(t) for t in line.split()[1:4]])
            elif line.startswith("f "):
                faces.append([int(t.split("/")[0]) for t in line.split()[1:]])
    return vertices, faces


def permute(vertices, axes):
    """axes like '-x,z,y': each output coordinate is an input axis, optionally negated."""
    spec = []
    for token in axes.split(","):
        token = token.strip()
        sign = -1.0 if token.startswith("-") else 1.0
        spec.append((sign, "xyz".index(token.lstrip("+-"))))
    return [[sign * v[i] for sign, i in spec] for v in vertices]


def normalized(vertices):
    """Moved so the lowest point is at y = 0 and scaled to height 1 (y is up for render_objs.py)."""
    lo = [min(v[i] for v in vertices) for i in range(3)]
    hi = [max(v[i] for v in vertices) for i in range(3)]
    s = 1.0 / (hi[1] - lo[1])
    centre = [(lo[i] + hi[i]) / 2 for i in range(3)]
    return [[(v[0] - centre[0]) * s, (v[1] - lo[1]) * s, (v[2] - centre[2]) * s] for v in vertices]


def tetrahedra(points, edge):
    """One regular tetrahedron of the given edge length centred on each point, faces outward."""
    a = edge / math.sqrt(8.0)
    corners = [(a, a, a), (a, -a, -a), (-a, a, -a), (-a, -a, a)]
    faces = [(1, 2, 3), (1, 4, 2), (1, 3, 4), (2, 4, 3)]
    vertices, out_faces = [], []
    for k, p in enumerate(points):
        vertices.extend([p[0] + c[0], p[1] + c[1], p[2] + c[2]] for c in corners)
        out_faces.extend([4 * k + i for i in f] for f in faces)
    return vertices, out_faces


def write_obj(path, vertices, faces):
    with open(path, "w") as f:
        f.writelines(f"v {v[0]:.6f} {v[1]:.6f} {v[2]:.6f}\n" for v in vertices)
        f.writelines("f " + " ".join(str(i) for i in face) + "\n" for face in faces)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out")
    p.add_argument("inputs", nargs="+", metavar="OBJ[@]")
    p.add_argument("--axes", default="-x,z,y")
    p.add_argument("--size", type=float, default=0.004, help="tetrahedron edge / bounding-box diagonal")
    p.add_argument("--width", type=int, default=1600)
    p.add_argument("--colors", default=None)
    args = p.parse_args(argv)
    blender = os.environ.get("BLENDER", "blender")
    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for k, name in enumerate(args.inputs):
            turn = name.endswith("@")
            path = name[:-1] if turn else name
            vertices, faces = read_obj(path)
            if turn:
                vertices = permute(vertices, args.axes)
            vertices = normalized(vertices)
            if not faces:
                lo = [min(v[i] for v in vertices) for i in range(3)]
                hi = [max(v[i] for v in vertices) for i in range(3)]
                vertices, faces = tetrahedra(vertices, args.size * math.dist(lo, hi))
            files.append(os.path.join(tmp, f"{k:02d}.obj"))
            write_obj(files[-1], vertices, faces)
        cmd = [blender, "-b", "--factory-startup", "--python", RENDER, "--", os.path.abspath(args.out),
               "--axis", "x", "--width", str(args.width)]
        if args.colors:
            cmd += ["--colors", args.colors]
        subprocess.run(cmd + files, check=True, stdout=subprocess.DEVNULL)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    sys.exit(main())
