# SPDX-License-Identifier: GPL-3.0-or-later
"""Batch bake: bind and bake the Sketch Transfer settings saved in a .blend file, headless.

    blender -b scene.blend --python-exit-code 1 --python addon/sketch_transfer/scripts/bake.py -- \\
        [--scene NAME] [--target MESH] [--mode relative|absolute|cache] [--cache FILE.pc2] [--frames START:END]
        [--rest-frame N] [--step N] [--inbetweens N] [--force-bind] [--clear]
        [--fbx FILE.fbx] [--obj-dir DIR] [--save | --output FILE.blend]
        [--range A:B [--piece FILE.pc2]] [--merge PIECE_OR_DIR ...]

--range bakes only output frames A .. B-1 to a piece (a PC2 file and FILE.pc2.json; default
//pieces/TARGET_AAAAA-BBBBB.pc2) and leaves the target as it was; --merge writes the bake from
pieces covering every output frame once, in the chosen --mode, identical to one bake (docs/farm.md).

Without --save or --output the result is not written to any .blend file (useful with --fbx or
--obj-dir). Exits with status 1 and one sentence on stderr when something is wrong.
"""

import argparse
import os
import sys
import time

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
ADDON_DIR = os.path.dirname(os.path.dirname(HERE))  # .../addon (holds the sketch_transfer package)


def _parser():
    p = argparse.ArgumentParser(prog="bake.py", description="Bake Sketch Transfer settings of a .blend file.")
    p.add_argument("--scene", help="scene to bake (default: the file's active scene)")
    p.add_argument("--target", metavar="MESH", help="which of the scene's targets to bake, by its mesh's name "
                   "(default: the one the panel shows)")
    p.add_argument("--mode", choices=("relative", "absolute", "cache"), help="how to store the result "
                   "(default: the panel's setting)")
    p.add_argument("--cache", metavar="FILE", help="point cache file for --mode cache")
    p.add_argument("--frames", metavar="START:END", help="frame range (default: the panel's setting)")
    p.add_argument("--rest-frame", type=int, metavar="N", help="rest frame of the sources")
    p.add_argument("--step", type=int, metavar="N", help="key frame step")
    p.add_argument("--inbetweens", type=int, metavar="N", help="in-betweens per key frame interval")
    p.add_argument("--force-bind", action="store_true", help="bind again even if the inputs did not change")
    p.add_argument("--clear", action="store_true", help="remove the bake instead of baking")
    p.add_argument("--range", metavar="A:B", help="bake only output frames A .. B-1 to a piece (docs/farm.md)")
    p.add_argument("--piece", metavar="FILE", help="the piece's PC2 file for --range")
    p.add_argument("--merge", nargs="+", metavar="PIECE", help="write the bake from pieces (files or folders)")
    p.add_argument("--fbx", metavar="FILE", help="export the target with its animation as FBX")
    p.add_argument("--obj-dir", metavar="DIR", help="export the target at every frame as an OBJ sequence")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--save", action="store_true", help="save the .blend file in place")
    out.add_argument("--output", metavar="FILE", help="save the result as another .blend file")
    return p


def _fail(message):
    sys.stderr.write("sketch_transfer: error: %s\n" % message)
    sys.stderr.flush()
    sys.exit(1)


def _frames(text):
    try:
        start, end = (int(v) for v in text.split(":"))
    except ValueError:
        _fail("--frames expects START:END with whole numbers, got %r." % text)
    return start, end


def _farm(args, scene, api):
    from sketch_transfer import bridge, farm
    if args.range and args.merge:
        _fail("--range and --merge are two steps; give one of them.")
    if args.merge:
        bridge.merge_pieces(scene, args.merge, args.mode.upper() if args.mode else None, args.cache)
        return
    try:
        span = farm.parse_range(args.range)
    except argparse.ArgumentTypeError as e:
        _fail("--range: %s." % e)
    target = api.settings().target
    piece = args.piece or "//pieces/%s_%05d-%05d.pc2" % (bpy.path.clean_name(target.name if target else "target"),
                                                         span[0], span[1])
    if piece.startswith("//") and not bpy.data.filepath:
        _fail("Save the .blend file first, or give --piece an absolute path.")
    bridge.bake_piece(scene, span, piece)


def main(argv):
    args = _parser().parse_args(argv)
    if ADDON_DIR not in sys.path:
        sys.path.insert(0, ADDON_DIR)
    import sketch_transfer
    if not hasattr(bpy.types.Scene, "sketch_transfer"):
        sketch_transfer.register()
    from sketch_transfer import api

    if args.scene:
        scene = bpy.data.scenes.get(args.scene)
        if scene is None:
            _fail("The file has no scene named %r." % args.scene)
        bpy.context.window.scene = scene
    scene = bpy.context.scene
    if args.target:
        try:
            api.use_target(args.target)
        except api.Error as e:
            _fail("--target: %s" % e)
    s = api.settings()
    if args.frames:
        s.use_scene_range = False
        s.frame_start, s.frame_end = _frames(args.frames)
    if args.rest_frame is not None:
        s.rest_frame = args.rest_frame
    if args.step is not None:
        if args.step < 1:
            _fail("--step must be at least 1, got %d." % args.step)
        s.key_step = args.step
    if args.inbetweens is not None:
        if args.inbetweens < 0:
            _fail("--inbetweens must be 0 or more, got %d." % args.inbetweens)
        s.inbetweens = args.inbetweens
    try:
        if args.range or args.merge:
            _farm(args, scene, api)
        elif args.clear:
            removed = api.clear()
            print("sketch_transfer: %s" % ("bake removed" if removed else "no bake to remove"))
        else:
            if args.force_bind:
                api.bind(force=True)
            mode = args.mode.upper() if args.mode else None
            job = api.bake_job(mode=mode, cache_path=args.cache)
            start = time.perf_counter()
            last = None
            for fraction, text in job.steps():
                if text != last:
                    print("sketch_transfer: %3d%% %s" % (int(100 * fraction), text))
                    last = text
            summary = job.summary
            print("sketch_transfer: baked %d frames (%d key frames, %s) in %.1f s"
                  % (summary["frames"], summary["keys"], summary["mode"].lower(), time.perf_counter() - start))
        if args.fbx:
            api.export_fbx(args.fbx)
            print("sketch_transfer: wrote %s" % args.fbx)
        if args.obj_dir:
            paths = api.export_obj_sequence(args.obj_dir)
            print("sketch_transfer: wrote %d OBJ files to %s" % (len(paths), args.obj_dir))
    except api.Error as e:
        _fail(str(e))
    if args.save:
        if not bpy.data.filepath:
            _fail("--save needs a .blend file; use --output FILE.blend.")
        bpy.ops.wm.save_mainfile()
        print("sketch_transfer: saved %s" % bpy.data.filepath)
    elif args.output:
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.output))
        print("sketch_transfer: saved %s" % args.output)


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else [])
