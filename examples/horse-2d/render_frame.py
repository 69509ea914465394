#!/usr/bin/env python3
"""Pictures of the 2D example: a contour frame next to the transferred horse (docs/2d-sources.md).

  python3 examples/horse-2d/render_frame.py OUT.png RESULT_DIR FRAME [--width 1800]

RESULT_DIR is the output of `python3 -m sketch_transfer run examples/horse-2d/job.json --out
RESULT_DIR`; FRAME a timeline frame of it. Three panels, side views: the contour of that frame
(drawn as a thin band, put into 3D by the job's plane transform, so it is where the bipyramid's rim
is), the transferred horse with that contour laid over it, and the 3D gallop frame the contour was
rendered from. Writes temporary OBJ files and runs scripts/render_objs.py in Blender (`blender` on
PATH or $BLENDER).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, "..", ".."))
RENDER = os.path.join(REPO, "scripts", "render_objs.py")
sys.path.insert(0, os.path.join(REPO, "addon"))

from sketch_transfer import objio, sources2d  # noqa: E402


def band(contour, plane, width_px, depth):
    """Quads along the closed contour, width_px wide in the image plane, lifted `depth` along the
    plane's normal (toward the camera of a side view from +x)."""
    vertices, faces = [], []
    n = len(contour)
    for i in range(n):
        (x0, y0), (x1, y1) = contour[i], contour[(i + 1) % n]
        dx, dy = x1 - x0, y1 - y0
        length = (dx * dx + dy * dy) ** 0.5 or 1.0
        ox, oy = -dy / length * width_px / 2, dx / length * width_px / 2
        k = len(vertices)
        for x, y in ((x0 - ox, y0 - oy), (x1 - ox, y1 - oy), (x1 + ox, y1 + oy), (x0 + ox, y0 + oy)):
            vertices.append(plane.point(x, y, depth))
        faces.append((k, k + 1, k + 2, k + 3))
    return vertices, faces


def write_obj(path, parts):
    with open(path, "w") as f:
        base = 0
        for vertices, faces in parts:
            f.writelines(f"v {v[0]:.6f} {v[1]:.6f} {v[2]:.6f}\n" for v in vertices)
            f.writelines("f " + " ".join(str(base + i + 1) for i in face) + "\n" for face in faces)
            base += len(vertices)


def mesh_part(path):
    m = objio.read_obj(path)
    p = m.positions
    vertices = list(zip(p[0::3], p[1::3], p[2::3]))
    return vertices, [tuple(m.triangles[i:i + 3]) for i in range(0, len(m.triangles), 3)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out")
    ap.add_argument("result")
    ap.add_argument("frame", type=int)
    ap.add_argument("--width", type=int, default=1800)
    args = ap.parse_args(argv)
    job_path = os.path.join(HERE, "job.json")
    with open(job_path) as f:
        job = json.load(f)
    with open(os.path.join(args.result, "report.json")) as f:
        report = json.load(f)
    entry = next(fr for fr in report["frames"] if fr.get("keyframe") == args.frame)
    source = job["sources"][0]
    contours, _ = sources2d.load_contours_json(os.path.join(HERE, source["contours"]))
    plane = sources2d.Plane.from_dict(source["plane"])
    outline = band(contours[args.frame], plane, 3.0, 0.3)
    gallop = os.path.join(os.path.dirname(os.path.normpath(os.path.join(HERE, job["target"]["mesh"]))),
                          f"{args.frame % 24 + 1:04d}.obj")
    with tempfile.TemporaryDirectory() as tmp:
        files = [os.path.join(tmp, f"{k}.obj") for k in range(3)]
        write_obj(files[0], [outline])
        write_obj(files[1], [mesh_part(os.path.join(args.result, entry["file"])), outline])
        write_obj(files[2], [mesh_part(gallop)])
        cmd = [os.environ.get("BLENDER", "blender"), "-b", "--factory-startup", "--python", RENDER, "--",
               os.path.abspath(args.out), "--axis", "x", "--width", str(args.width),
               "--colors", "0.2:0.2:0.2,0.85:0.75:0.6,0.6:0.7:0.9"]
        subprocess.run(cmd + files, check=True, stdout=subprocess.DEVNULL)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    sys.exit(main())
