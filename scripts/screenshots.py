# SPDX-License-Identifier: GPL-3.0-or-later
"""Screenshots of the real Blender UI for the docs (docs/images/ui-*.png).

Run by scripts/screenshots.sh, which first builds the demo scene headless (demo/run_demo.py) and
then opens it in Blender's full UI on a virtual display:

    xvfb-run -a -s "-screen 0 1600x900x24" blender --factory-startup --enable-event-simulate \
        DEMO.blend --python scripts/screenshots.py -- OUTDIR [--raw DIR] [--result FILE]

A ``bpy.app.timers`` callback drives the UI the way a user does: it opens the sidebar, picks the
Sketch Transfer tab and widens the sidebar with simulated mouse events, opens and closes the
panels by clicking their headers, presses the add-on's buttons (Bind, Bake, Draw) in the 3D view,
draws a stroke with the pen, plays the animation, and takes ``bpy.ops.screen.screenshot`` after
each step. Python cannot read where Blender put a panel, so the script finds the headers in the
screenshot itself (the panel colours and the rows of header text; see :func:`find_headers`).

Every panel and list of the add-on is wrapped so that its draw calls are counted and any exception
is kept; the result file (JSON) lists them, and a run with a draw error, a failed step or a missing
picture exits non-zero through screenshots.sh. Each picture is cropped to the part it is about and
written with a small pure-Python PNG writer (palette PNG when the crop would exceed MAX_BYTES).
"""

import json
import os
import shutil
import struct
import sys
import tempfile
import time
import traceback
import zlib

import addon_utils
import bpy
from mathutils import Vector

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
ADDON_DIR = os.path.join(ROOT, "addon", "sketch_transfer")

MAX_BYTES = 400_000          # each PNG stays under this
SIDEBAR_WIDTH = None         # pixels, or None: the factory width, which the pictures show (the panel is made for it)
TIME_LIMIT = 1500.0         # seconds for the whole drive, then give up (the bake under Xvfb at load 10 takes minutes)
SUBPANELS = ("SKETCH_TRANSFER_PT_pairs", "SKETCH_TRANSFER_PT_pair", "SKETCH_TRANSFER_PT_options",
             "SKETCH_TRANSFER_PT_frames", "SKETCH_TRANSFER_PT_output")  # in drawing order
MAIN = "SKETCH_TRANSFER_PT_main"


def parse_args(argv):
    argv = argv[argv.index("--") + 1:] if "--" in argv else []
    out, raw, result = os.path.join(ROOT, "docs", "images"), None, None
    rest = list(argv)
    while rest:
        a = rest.pop(0)
        if a == "--raw":
            raw = rest.pop(0)
        elif a == "--result":
            result = rest.pop(0)
        else:
            out = a
    return os.path.abspath(out), raw, result


OUT, RAW, RESULT = parse_args(sys.argv)
RAW = RAW or tempfile.mkdtemp(prefix="st-shots-")
os.makedirs(OUT, exist_ok=True)
os.makedirs(RAW, exist_ok=True)
report = {"out": OUT, "raw": RAW, "written": {}, "skipped": {}, "drawn": {}, "draw_errors": [],
          "errors": [], "notes": []}


# ------------------------------------------------------------------------------------------------
# PNG: read Blender's screenshots, crop them, write them back small (pure Python + zlib)
# ------------------------------------------------------------------------------------------------


class Picture:
    """An 8-bit RGB picture: ``rows`` top to bottom, each a bytearray of 3 * width."""

    def __init__(self, width, height, rows):
        self.width, self.height, self.rows = width, height, rows

    @classmethod
    def load(cls, path):
        with open(path, "rb") as fh:
            data = fh.read()
        if data[:8] != b"\x89PNG\r\n\x1a\n":
            raise ValueError("%s is not a PNG file" % path)
        pos, idat, header = 8, [], None
        while pos < len(data):
            n, kind = struct.unpack(">I4s", data[pos:pos + 8])
            body = data[pos + 8:pos + 8 + n]
            pos += 12 + n
            if kind == b"IHDR":
                header = struct.unpack(">IIBBBBB", body)
            elif kind == b"IDAT":
                idat.append(body)
            elif kind == b"IEND":
                break
        w, h, depth, ctype, _, _, interlace = header
        if depth != 8 or interlace or ctype not in (2, 6):
            raise ValueError("%s: only 8-bit RGB/RGBA non-interlaced PNG files are read" % path)
        bpp = 3 if ctype == 2 else 4
        raw = zlib.decompress(b"".join(idat))
        stride = w * bpp
        prev = bytearray(stride)
        rows = []
        for y in range(h):
            i = y * (stride + 1)
            kind, line = raw[i], bytearray(raw[i + 1:i + 1 + stride])
            _unfilter(kind, line, prev, bpp)
            prev = line
            if bpp == 4:
                del line[3::4]
            rows.append(line)
        return cls(w, h, rows)

    def crop(self, x0, y0, x1, y1):
        x0, y0 = max(0, int(x0)), max(0, int(y0))
        x1, y1 = min(self.width, int(x1)), min(self.height, int(y1))
        return Picture(x1 - x0, y1 - y0, [bytearray(r[3 * x0:3 * x1]) for r in self.rows[y0:y1]])

    def pixel(self, x, y):
        r = self.rows[y]
        return tuple(r[3 * x:3 * x + 3])

    def save(self, path, max_bytes=MAX_BYTES):
        """Lossless RGB if it fits in max_bytes (or the picture has at most 256 colours, then as a
        palette), else a 256-colour palette by median cut."""
        colours = set()
        for r in self.rows:
            colours.update(bytes(r[i:i + 3]) for i in range(0, len(r), 3))
            if len(colours) > 256:
                break
        if len(colours) <= 256:
            data = self._palette_png(sorted(colours))
        else:
            data = self._png(2, [b"\x00" + bytes(r) for r in self.rows])
            if len(data) > max_bytes:
                data = self._palette_png(self._median_cut(256))
        with open(path, "wb") as fh:
            fh.write(data)
        return len(data)

    def _png(self, ctype, lines, palette=None):
        def chunk(kind, body):
            return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
        out = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", self.width, self.height, 8, ctype, 0, 0, 0))
        if palette is not None:
            out += chunk(b"PLTE", b"".join(palette))
        return out + chunk(b"IDAT", zlib.compress(b"".join(lines), 9)) + chunk(b"IEND", b"")

    def _palette_png(self, palette):
        palette = [bytes(p) for p in palette]
        index = {p: i for i, p in enumerate(palette)}
        cache = {}

        def nearest(c):
            hit = index.get(c)
            if hit is None:
                hit = cache.get(c)
                if hit is None:
                    r, g, b = c
                    hit = min(range(len(palette)), key=lambda i: (palette[i][0] - r) ** 2 + (palette[i][1] - g) ** 2
                              + (palette[i][2] - b) ** 2)
                    cache[c] = hit
            return hit
        lines = []
        for r in self.rows:
            lines.append(b"\x00" + bytes(nearest(bytes(r[i:i + 3])) for i in range(0, len(r), 3)))
        return self._png(3, lines, palette)

    def _median_cut(self, count):
        hist = {}
        for r in self.rows:
            for i in range(0, len(r), 3):
                c = (r[i], r[i + 1], r[i + 2])
                hist[c] = hist.get(c, 0) + 1
        boxes = [list(hist.items())]
        while len(boxes) < count:
            # split the box with the most pixels along its widest channel, at the weighted median
            boxes.sort(key=lambda b: sum(n for _, n in b) if len(b) > 1 else -1)
            box = boxes.pop()
            if len(box) < 2:
                boxes.append(box)
                break
            ch = max(range(3), key=lambda k: max(c[k] for c, _ in box) - min(c[k] for c, _ in box))
            box.sort(key=lambda e: e[0][ch])
            total, acc, cut = sum(n for _, n in box), 0, 1
            for i, (_, n) in enumerate(box):
                acc += n
                if acc * 2 >= total:
                    cut = min(max(i + 1, 1), len(box) - 1)
                    break
            boxes += [box[:cut], box[cut:]]
        palette = []
        for box in boxes:
            total = sum(n for _, n in box)
            palette.append(bytes(round(sum(c[k] * n for c, n in box) / total) for k in range(3)))
        return palette


def _unfilter(kind, line, prev, bpp):
    n = len(line)
    if kind == 0:
        return
    if kind == 1:
        for x in range(bpp, n):
            line[x] = (line[x] + line[x - bpp]) & 255
    elif kind == 2:
        for x in range(n):
            line[x] = (line[x] + prev[x]) & 255
    elif kind == 3:
        for x in range(n):
            line[x] = (line[x] + (((line[x - bpp] if x >= bpp else 0) + prev[x]) >> 1)) & 255
    elif kind == 4:
        for x in range(n):
            a = line[x - bpp] if x >= bpp else 0
            b = prev[x]
            c = prev[x - bpp] if x >= bpp else 0
            p = a + b - c
            pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            line[x] = (line[x] + (a if pa <= pb and pa <= pc else (b if pb <= pc else c))) & 255
    else:
        raise ValueError("unknown PNG filter %d" % kind)


def runs(pic, x, y0, y1):
    """The colour runs down column x from row y0 to y1: [(first row, last row, colour)]."""
    out = []
    for y in range(max(0, y0), min(pic.height, y1)):
        c = pic.pixel(x, y)
        if out and out[-1][2] == c:
            out[-1][1] = y
        else:
            out.append([y, y, c])
    return [tuple(r) for r in out]


# ------------------------------------------------------------------------------------------------
# The add-on, registered as an installed add-on (so that the preferences list it), draws counted
# ------------------------------------------------------------------------------------------------


def enable_addon():
    scripts = tempfile.mkdtemp(prefix="st-scripts-")
    os.makedirs(os.path.join(scripts, "addons"))
    os.symlink(ADDON_DIR, os.path.join(scripts, "addons", "sketch_transfer"))
    bpy.context.preferences.filepaths.script_directory = scripts
    bpy.utils.refresh_script_paths()
    addon_utils.modules_refresh()
    mod = addon_utils.enable("sketch_transfer", default_set=True, handle_error=None)
    report["scripts_dir"] = scripts
    if mod is None or not hasattr(bpy.types.Scene, "sketch_transfer"):
        raise RuntimeError("the add-on did not register from %s" % ADDON_DIR)
    return mod


def _counted(cls, method, inner):
    """``inner`` wrapped: counts its calls, keeps its exceptions. Blender passes as many arguments
    as the function's code declares, so the wrapper has exactly the method's signature."""
    def call(self, args):
        report["drawn"][cls.__name__] = report["drawn"].get(cls.__name__, 0) + 1
        try:
            return inner(self, *args)
        except Exception as e:
            report["draw_errors"].append("%s: %s: %s" % (cls.__name__, type(e).__name__, e))
            raise
    if method == "draw":
        def counted(self, context):
            return call(self, (context,))
    else:
        def counted(self, context, layout, data, item, icon, active_data, active_propname, index):
            return call(self, (context, layout, data, item, icon, active_data, active_propname, index))
    return counted


def count_draws(ui):
    """Wraps every panel's draw and every list's draw_item of the add-on."""
    for cls in ui.classes:
        method = "draw_item" if issubclass(cls, bpy.types.UIList) else "draw"
        setattr(cls, method, _counted(cls, method, getattr(cls, method)))


bpy.context.preferences.view.show_splash = False
try:
    ADDON = enable_addon()
    from sketch_transfer import blender_versions, bridge, operators, ui  # noqa: E402
    count_draws(ui)
except Exception as e:  # no UI to drive: say why and leave
    report["errors"].append("setup: %s: %s" % (type(e).__name__, e))
    traceback.print_exc()
    shutil.rmtree(report.pop("scripts_dir", ""), ignore_errors=True)
    if RESULT:
        with open(RESULT, "w") as fh:
            json.dump(report, fh, indent=1)
    bpy.ops.wm.quit_blender()

_bake_ends = []
_inner_end = operators._JobOperator._end


def _observed_end(self, context):  # only observes: the bake's last step, for the progress picture
    _bake_ends.append(time.time())
    return _inner_end(self, context)


operators._JobOperator._end = _observed_end


# ------------------------------------------------------------------------------------------------
# The window, its areas, events
# ------------------------------------------------------------------------------------------------


def window():
    return bpy.context.window_manager.windows[0]


def area_of(kind):
    for area in window().screen.areas:
        if area.type == kind:
            return area
    raise RuntimeError("no %s area in the window" % kind)


def region_of(area, kind):
    for r in area.regions:
        if r.type == kind:
            return r
    raise RuntimeError("no %s region in the %s area" % (kind, area.type))


def view3d():
    area = area_of("VIEW_3D")
    return area, region_of(area, "WINDOW"), region_of(area, "UI")


def override(area=None, region=None):
    area = area or view3d()[0]
    return bpy.context.temp_override(window=window(), area=area, region=region or region_of(area, "WINDOW"))


def png_rect(obj):
    """(x0, y0, x1, y1) of an area or region in screenshot pixels (top-left origin)."""
    h = window().height
    return obj.x, h - (obj.y + obj.height), obj.x + obj.width, h - obj.y


def event_xy(px, py):
    """Window event coordinates (bottom-left origin) of a screenshot pixel."""
    return int(px), int(window().height - 1 - py)


def move(px, py):
    x, y = event_xy(px, py)
    window().event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)


def click(px, py, **mods):
    """A generator: the pointer moves there first, then (once Blender saw it) the button."""
    x, y = event_xy(px, py)
    win = window()
    win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    yield 0.1
    win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y, **mods)
    win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y, **mods)
    yield 0.2


def wheel(px, py, down=True, **mods):
    """A generator, like click()."""
    x, y = event_xy(px, py)
    win = window()
    win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    yield 0.1
    win.event_simulate(type="WHEELDOWNMOUSE" if down else "WHEELUPMOUSE", value="PRESS", x=x, y=y, **mods)


def redraw_all():
    for area in window().screen.areas:
        area.tag_redraw()


def screenshot(name, load=True):
    """Takes the whole window; returns the Picture, or with load=False its file (kept in RAW).
    Reading a PNG in pure Python takes about a second: not while a modal operator runs."""
    path = os.path.join(RAW, name + ".png")
    with bpy.context.temp_override(window=window(), area=window().screen.areas[0]):
        bpy.ops.screen.screenshot(filepath=path)
    return Picture.load(path) if load else path


def settle(seconds=0.4):
    """Redraw everything, then wait (a generator step)."""
    redraw_all()
    yield seconds


def write(name, pic, what):
    path = os.path.join(OUT, name)
    size = pic.save(path)
    report["written"][name] = {"size": [pic.width, pic.height], "bytes": size, "what": what}
    print("[screenshots] %s: %dx%d, %d bytes: %s" % (name, pic.width, pic.height, size, what), flush=True)


def skip(name, why):
    report["skipped"][name] = why
    print("[screenshots] %s skipped: %s" % (name, why), flush=True)


def draws_during(seconds=0.4):
    """Counts of draw calls while everything redraws once (a generator; the dict fills in)."""
    before = dict(report["drawn"])
    out = {}
    yield from settle(seconds)
    for k, v in report["drawn"].items():
        if v - before.get(k, 0):
            out[k] = v - before.get(k, 0)
    draws_during.last = out


# ------------------------------------------------------------------------------------------------
# The sidebar: tab, width, panel headers
# ------------------------------------------------------------------------------------------------


class Sidebar:
    """Where the Sketch Transfer panels are on screen, found in a screenshot by find_headers().

    ``headers``: the centre row of each sub-panel header while all of them are closed (a header
    keeps that row while only sub-panels below it open); ``panel``: the panels' colour; ``top``,
    ``end``: the rows of the main panel (sub-panels closed); ``right``: its last column."""

    def __init__(self):
        self.headers = None

    def rect(self):
        return png_rect(view3d()[2])

    def column(self):
        return self.rect()[0] + 10  # left of every box and label, inside the panel

    def find_headers(self, pic):
        """All sub-panels closed: the panel is one colour down column(), from the main header to
        the last closed header; the header labels are the last five rows of text above its end."""
        x0, y0, x1, y1 = self.rect()
        rs = [r for r in runs(pic, self.column(), y0, y1) if r[1] - r[0] > 20]
        if not rs:
            raise RuntimeError("no panel found in the sidebar")
        top, end, colour = rs[0]
        text_rows = []
        for y in range(top, end + 1):
            row = pic.rows[y]
            if any(row[3 * x] > 170 for x in range(x0 + 25, x0 + 150)):
                if text_rows and text_rows[-1][1] == y - 1:
                    text_rows[-1][1] = y
                else:
                    text_rows.append([y, y])
        if len(text_rows) < len(SUBPANELS) + 2:
            raise RuntimeError("found %d rows of text in the panel, expected at least %d"
                               % (len(text_rows), len(SUBPANELS) + 2))
        centres = [(a + b) // 2 for a, b in text_rows[-len(SUBPANELS):]]
        gaps = [b - a for a, b in zip(centres, centres[1:])]
        if max(gaps) - min(gaps) > 3 or not 18 <= min(gaps) <= 40:
            raise RuntimeError("the closed headers are not evenly spaced: %s" % gaps)
        self.panel, self.top, self.end, self.headers = colour, top, end, dict(zip(SUBPANELS, centres))
        # the panel's right edge: the last of ten panel-coloured pixels in a row (the tabs beside it
        # have a one-pixel edge of the same colour)
        row = [tuple(pic.rows[top + 6][3 * x:3 * x + 3]) for x in range(x0, x1)]
        self.right = x0 + max(i for i in range(9, len(row)) if all(c == colour for c in row[i - 9:i + 1]))
        self.header_height = round(sum(gaps) / len(gaps))
        return self.headers

    def click_header(self, name):
        yield from click(self.rect()[0] + 140, self.headers[name])

    def body(self, pic, name):
        """(first row, last row) of the open sub-panel ``name`` in ``pic`` (sidebar unscrolled):
        sub-panel bodies are a darker colour than the panel and the headers."""
        y = self.headers[name] + self.header_height // 2
        for a, b, c in runs(pic, self.column(), y, self.rect()[3]):
            if b - a > 20 and c != self.panel:
                return a, b
        raise RuntimeError("the body of %s is not in the picture" % name)


SIDEBAR = Sidebar()


def open_panels(names):
    """From all sub-panels closed: finds the headers again (the status box above them changes
    height with what it says: bound, warnings, baked, stale), opens ``names`` (bottom first, so the
    headers above keep their place), then checks that exactly these draw."""
    yield from settle()
    SIDEBAR.find_headers(screenshot("headers"))
    for name in sorted(names, key=SUBPANELS.index, reverse=True):
        yield from SIDEBAR.click_header(name)
    yield from draws_during()
    drawn = {k for k in draws_during.last if k in SUBPANELS}
    if drawn != set(names):
        raise RuntimeError("after opening %s the sub-panels drawn are %s" % (sorted(names), sorted(drawn)))


def close_panels(names):
    """The reverse of open_panels: top first, each at its closed place."""
    for name in sorted(names, key=SUBPANELS.index):
        yield from SIDEBAR.click_header(name)
    yield from draws_during()
    drawn = {k for k in draws_during.last if k in SUBPANELS}
    if drawn:
        raise RuntimeError("after closing %s these sub-panels still draw: %s" % (sorted(names), sorted(drawn)))


def scroll_sidebar(rows):
    """Scrolls the sidebar down by about ``rows`` pixels (negative: up). Blender's View2D scroll
    operators move 40 pixels a call and stop at the ends of the content."""
    area, _, ui_region = view3d()
    op = bpy.ops.view2d.scroll_down if rows > 0 else bpy.ops.view2d.scroll_up
    with override(area, ui_region):
        for _ in range((abs(rows) + 39) // 40):
            op()


def pick_tab():
    """Scroll the wheel over the sidebar's tabs until the add-on's main panel draws."""
    x0, y0, x1, y1 = SIDEBAR.rect()
    for _ in range(8):
        yield from draws_during(0.3)
        if MAIN in draws_during.last:
            return
        yield from wheel(x1 - 8, y0 + 40)
    raise RuntimeError("the Sketch Transfer tab did not open")


def widen_sidebar(width):
    """Drag the sidebar's left edge (its action zone, just inside the panel edge)."""
    ui_region = view3d()[2]
    x0, y0, x1, y1 = png_rect(ui_region)
    ex, ey = x0 + 8, (y0 + y1) // 2
    for dx in (0, 1, 2):
        move(ex + dx, ey)
        yield 0.05
    ex += 2
    x, y = event_xy(ex, ey)
    win = window()
    win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
    yield 0.05
    target = ex - (width - ui_region.width)
    for k in range(1, 11):
        move(ex + (target - ex) * k / 10, ey)
        yield 0.03
    x, y = event_xy(target, ey)
    win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
    yield 0.3
    got = view3d()[2].width
    if abs(got - width) > 12:
        report["notes"].append("the sidebar is %d pixels wide, not %d" % (got, width))


# ------------------------------------------------------------------------------------------------
# The pictures
# ------------------------------------------------------------------------------------------------


def sidebar_crop(pic, y0, y1, tabs=False, margin=4):
    x0, _, x1, _ = SIDEBAR.rect()
    right = x1 if tabs else SIDEBAR.right + margin + 1
    return pic.crop(x0 + 1, y0 - margin, right, y1 + margin + 1)


def left_column_crop(pic):
    """The window without the outliner and the properties editor (x up to the 3D view's right)."""
    area = view3d()[0]
    return pic.crop(0, 0, area.x + area.width, pic.height)


def pair_index(name):
    names = [p.name for p in bpy.context.scene.sketch_transfer.pairs]
    return names.index(name)


def set_active_object(name):
    ob = bpy.data.objects[name]
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    ob.select_set(True)
    bpy.context.view_layer.objects.active = ob


def shot_demo_opened():
    pic = screenshot("demo-opened")
    write("ui-demo-opened.png", left_column_crop(pic),
          "demo.blend just opened: camera view of the targets at frame 1, the sidebar on the Sketch Transfer tab")


def shot_panel():
    with override():
        result = bpy.ops.sketch_transfer.bind()
    if result != {"FINISHED"}:
        raise RuntimeError("Bind returned %s" % result)
    yield from settle()
    pic = screenshot("panel")
    SIDEBAR.find_headers(pic)  # the status box grew with the bind's lines
    write("ui-panel.png", sidebar_crop(pic, SIDEBAR.top, SIDEBAR.end, tabs=True),
          "the main panel after Bind: target, status box (bound, baked), Bind/Preview/Bake/Clear Bake")


def shot_pairs():
    yield from open_panels(["SKETCH_TRANSFER_PT_pairs"])
    # Shift+wheel over a list grows it by one row a step: show all eight pairs
    top = SIDEBAR.headers["SKETCH_TRANSFER_PT_pairs"] + SIDEBAR.header_height
    count = len(bpy.context.scene.sketch_transfer.pairs)
    for _ in range(count):
        yield from draws_during(0.3)
        rows = draws_during.last.get("SKETCH_TRANSFER_UL_pairs", 0)
        if rows >= count:
            break
        yield from wheel(SIDEBAR.rect()[0] + 110, top + 40, down=True, shift=True)
    else:
        report["notes"].append("the pairs list shows %d of %d pairs" % (rows, count))
    pic = screenshot("pairs")
    a, b = SIDEBAR.body(pic, "SKETCH_TRANSFER_PT_pairs")
    h = SIDEBAR.headers["SKETCH_TRANSFER_PT_pairs"] - SIDEBAR.header_height // 2
    write("ui-pairs.png", sidebar_crop(pic, h, b),
          "the Sketch Pairs list: %d pairs with their colours and sources" % rows)
    yield from close_panels(["SKETCH_TRANSFER_PT_pairs"])


def _rows_agree(a, b, d, y0, y1):
    """Fraction of the non-blank sidebar rows of ``b`` (rows y0..y1) that equal row y + d of ``a``."""
    xa, xb = SIDEBAR.rect()[0] + 12, SIDEBAR.right - 12
    same = total = 0
    for y in range(y0, y1):
        if not y0 <= y + d < y1:
            continue
        rb = bytes(b.rows[y][3 * xa:3 * xb])
        if len(set(rb[i:i + 3] for i in range(0, len(rb), 3))) <= 2:
            continue  # blank rows agree at any shift
        total += 1
        same += rb == bytes(a.rows[y + d][3 * xa:3 * xb])
    return same / total if total else 1.0, total


def tall_panel_pictures(name, tag):
    """The sub-panel ``name`` open, seen from the top and scrolled down in steps of 400 pixels to
    its end. Each step's shift is read from the sidebar's View2D and checked against the pictures
    (consecutive ones must agree where they overlap). Sets tall_panel_pictures.last to
    (pictures [(Picture, shift)], head, end): head and end are unscrolled rows bounding the panel."""
    yield from open_panels([name])
    x0, y0, x1, y1 = SIDEBAR.rect()
    area = view3d()[0]
    move(area.x + area.width // 3, y1 - 200)  # the pointer off the sidebar: no row highlighted under it
    view_y = lambda: view3d()[2].view2d.region_to_view(0, 0)[1]  # noqa: E731
    v0 = view_y()
    pictures = [(screenshot("%s-0" % tag), 0)]
    for step in range(1, 12):
        scroll_sidebar(400)
        yield from settle()
        shift = int(round(v0 - view_y()))
        if shift <= pictures[-1][1]:
            break  # the view stopped at the end of the panels
        pic = screenshot("%s-%d" % (tag, step))
        prev, prev_shift = pictures[-1]
        frac, rows = _rows_agree(prev, pic, shift - prev_shift, SIDEBAR.top, y1 - 8)
        if rows and frac < 0.95:
            raise RuntimeError("%s: the sidebar scrolled by %d pixels does not match the picture before "
                               "(%.0f%% of %d rows)" % (name, shift - prev_shift, 100 * frac, rows))
        pictures.append((pic, shift))
    last, shift = pictures[-1]
    body = [r for r in runs(last, SIDEBAR.column(), max(SIDEBAR.top, SIDEBAR.headers[name] - shift), y1)
            if r[2] != SIDEBAR.panel and r[1] - r[0] > 20]
    if not body:
        raise RuntimeError("the body of %s is not in view after scrolling to its end" % name)
    head = SIDEBAR.headers[name] - SIDEBAR.header_height // 2
    tall_panel_pictures.last = (pictures, head, body[0][1] + shift)
    scroll_sidebar(-400 * len(pictures) - 400)
    yield from settle()
    yield from close_panels([name])


def tall_panel_crop(file_name, extra=0, start=None, margin=4):
    """The panel of tall_panel_pictures.last as one picture, each row from the first picture that
    shows it unobstructed (below the main panel's top, above the region's bottom edge); ``extra``
    rows below its body (a closed child panel's header), ``start`` an unscrolled row to begin at."""
    pictures, head, end = tall_panel_pictures.last
    x0, y0, x1, y1 = SIDEBAR.rect()
    first, last = (head if start is None else start) - margin, end + extra + margin
    last = min(last, y1 - 1 + pictures[-1][1])  # a panel that ends at the region's bottom edge
    rows, used = [], set()
    for r in range(first, last + 1):
        for k, (pic, shift) in enumerate(pictures):
            bottom = y1 - 1 if k == len(pictures) - 1 else y1 - 8  # the last one: nothing further below
            if SIDEBAR.top <= r - shift <= bottom:
                rows.append(pic.rows[r - shift][3 * (x0 + 1):3 * (SIDEBAR.right + margin + 1)])
                used.add(k)
                break
        else:
            raise RuntimeError("%s: row %d is in no picture" % (file_name, r))
    if len(used) > 1:
        report["notes"].append("%s: the panel (%d rows) is taller than the sidebar: %d screenshots, scrolled by %s, "
                               "joined" % (file_name, last - first, len(used), [pictures[k][1] for k in sorted(used)]))
    return Picture(len(rows[0]) // 3, len(rows), rows)


def active_pair_pictures(pair_name, tag):
    bpy.context.scene.sketch_transfer.active_pair_index = pair_index(pair_name)
    yield from tall_panel_pictures("SKETCH_TRANSFER_PT_pair", tag)


def shot_active_pair():
    yield from active_pair_pictures("near wheel", "active-pair")
    write("ui-active-pair.png", tall_panel_crop("ui-active-pair.png", extra=SIDEBAR.header_height - 6),
          "the Active Pair panel of 'near wheel': source Wheel 2D, both strokes Inside with their view directions, "
          "radii, target plane, scale, and the closed Bind Report")


def shot_keys():
    yield from active_pair_pictures("tail", "keys")
    pictures, head, end = tall_panel_pictures.last
    write("ui-keys.png", tall_panel_crop("ui-keys.png", start=end - 233),
          "the end of the Active Pair panel of 'tail': mapping and its weight/scale keys along the target stroke")


def shot_tall_subpanel(name, file_name, what, extra=0):
    yield from tall_panel_pictures(name, file_name)
    write(file_name + ".png", tall_panel_crop(file_name + ".png", extra), what)


def shot_import():
    """File > Import > Mesh Sequence as Source, its file browser on an OBJ sequence of the demo's
    snake (written here, 24 frames), with the operator's settings in the browser's sidebar."""
    from sketch_transfer import objio

    folder = os.path.join(tempfile.mkdtemp(prefix="st-seq-"), "snake")
    os.makedirs(folder)
    scene = bpy.context.scene
    snake = bpy.data.objects["Snake"]
    frame = scene.frame_current
    for f in range(1, 25):
        scene.frame_set(f)
        ev = snake.evaluated_get(bpy.context.evaluated_depsgraph_get())
        me = ev.to_mesh()
        pos = [c for v in me.vertices for c in v.co]
        tris = [i for poly in me.polygons for i in poly.vertices]  # the snake is all triangles and quads
        sizes = [len(poly.vertices) for poly in me.polygons]
        ev.to_mesh_clear()
        mesh = objio.ObjMesh(pos, None, sizes, tris)
        objio.write_obj(os.path.join(folder, "snake_%04d.obj" % f), pos, mesh)
    scene.frame_set(frame)
    before = len(bpy.context.window_manager.windows)
    with override():
        bpy.ops.sketch_transfer.import_sequence("INVOKE_DEFAULT", directory=folder + os.sep, step=2.0,
                                                y_up=False)
    for _ in range(20):
        yield 0.3
        if len(bpy.context.window_manager.windows) > before:
            break
    else:
        skip("ui-import.png", "the file browser did not open in its own window")
        return
    browser = bpy.context.window_manager.windows[-1]
    yield 1.0
    for area in browser.screen.areas:
        area.tag_redraw()
    yield 0.6
    path = os.path.join(RAW, "import.png")
    with bpy.context.temp_override(window=browser, area=browser.screen.areas[0]):
        bpy.ops.screen.screenshot(filepath=path)
    pic = Picture.load(path)
    write("ui-import.png", pic, "File > Import > Mesh Sequence as Source: the file browser on a 24-file OBJ "
          "sequence, with Files, Pattern, Offset, Step, Rest File, Store As, Y Up and Name in its sidebar")
    file_area = next(a for a in browser.screen.areas if a.type == "FILE_BROWSER")
    with bpy.context.temp_override(window=browser, area=file_area,
                                   region=next(r for r in file_area.regions if r.type == "WINDOW")):
        bpy.ops.file.cancel()
    yield from settle(0.5)


def changed_box(a, b, x0, y0, x1, y1, least=48):
    """(x0, y0, x1, y1) around the pixels of the window rect where pictures a and b differ by at least
    ``least`` in a channel (a popup; not the viewport's anti-aliasing passes), or None."""
    box = None
    for y in range(y0, y1):
        ra, rb = a.rows[y], b.rows[y]
        if ra[3 * x0:3 * x1] == rb[3 * x0:3 * x1]:
            continue
        xs = [x for x in range(x0, x1) if max(abs(ra[3 * x + c] - rb[3 * x + c]) for c in range(3)) >= least]
        if not xs:
            continue
        lo, hi = xs[0], xs[-1] + 1
        box = (lo, y, hi, y + 1) if box is None else (min(box[0], lo), box[1], max(box[2], hi), y + 1)
    return box


def shot_clip_mask():
    """File > Import > Movie Clip Mask as 2D Source: its dialog, on a Movie Clip and a Mask made here (a
    picture of a disc and a closed 8-point spline around it); both are removed again afterwards."""
    import math

    w, h = 320, 180
    rows = []
    for y in range(h):
        row = bytearray()
        for x in range(w):
            row += b"\xe6\xe6\xe6" if ((x - 160) / 60.0) ** 2 + ((y - 90) / 50.0) ** 2 <= 1.0 else b"\x14\x14\x14"
        rows.append(row)
    path = os.path.join(tempfile.mkdtemp(prefix="st-clip-"), "disc_0001.png")
    Picture(w, h, rows).save(path)
    clip = bpy.data.movieclips.load(path)
    clip.name = "Disc"
    mask = bpy.data.masks.new("Disc outline")
    spline = mask.layers.new(name="outline").splines.new()
    spline.points.add(7)
    spline.use_cyclic = True
    for k, p in enumerate(spline.points):
        a = 2.0 * math.pi * k / 8
        p.co = (0.5 + 0.19 * math.cos(a), 0.5 + 0.16 * math.sin(a))
        p.handle_type = "AUTO"
    area, region, ui = view3d()
    x0, y0, x1, y1 = png_rect(region)
    x1 = min(x1, png_rect(ui)[0])  # the sidebar (over the view) redraws on its own: left of it only
    move((x0 + x1) // 2 - 150, (y0 + y1) // 2 - 60)
    yield from settle(0.6)
    before = screenshot("clip-mask-before")
    with override():
        bpy.ops.sketch_transfer.import_clip_mask("INVOKE_DEFAULT", clip=clip.name, mask=mask.name)
    yield from settle(1.0)
    after = screenshot("clip-mask")
    box = changed_box(before, after, x0, y0, x1, y1)
    if box is None:
        skip("ui-clip-mask.png", "the dialog did not show in the screenshot")
    else:
        bx0, by0, bx1, by1 = box
        write("ui-clip-mask.png", after.crop(max(0, bx0 - 8), max(0, by0 - 8), min(after.width, bx1 + 8),
                                             min(after.height, by1 + 8)),
              "File > Import > Movie Clip Mask as 2D Source: the dialog with the clip and Mask filled in, layer, "
              "spline, frames and the 2D settings")
    win = window()
    ex, ey = event_xy((x0 + x1) // 2 - 150, (y0 + y1) // 2 - 60)
    win.event_simulate(type="ESC", value="PRESS", x=ex, y=ey)
    win.event_simulate(type="ESC", value="RELEASE", x=ex, y=ey)
    yield from settle(0.6)
    if "Disc outline" in bpy.data.objects:
        raise RuntimeError("Esc on the Movie Clip Mask dialog imported the Mask")
    bpy.data.masks.remove(mask)
    bpy.data.movieclips.remove(clip)
    yield from settle(0.4)


def shot_bake_progress():
    del _bake_ends[:]
    with override():
        result = bpy.ops.sketch_transfer.bake("INVOKE_DEFAULT")
    if "RUNNING_MODAL" not in result:
        raise RuntimeError("Bake (invoked) returned %s" % result)
    start = time.time()
    shots = []
    while not _bake_ends and time.time() - start < 600:
        yield 0.35
        if _bake_ends:
            break
        shots.append((time.time() - start, bpy.context.scene.frame_current,
                      screenshot("bake-%02d" % len(shots), load=False)))
    if not _bake_ends:
        raise RuntimeError("the bake did not end within 600 s")
    took = _bake_ends[0] - start
    rec = bridge.bake_record(bpy.context.scene.sketch_transfer.target) or {}
    if len(rec.get("times", [])) != bpy.context.scene.frame_end - bpy.context.scene.frame_start + 1:
        raise RuntimeError("the invoked bake did not finish: its record holds %d frames" % len(rec.get("times", [])))
    # a picture from the middle of the bake, taken while it was still running
    running = [s for s in shots if s[0] < took - 0.3]
    if not running:
        skip("ui-bake-progress.png", "the bake took %.1f s: no picture was taken while it ran" % took)
        return
    t, frame, path = running[len(running) // 2]
    pic = Picture.load(path)
    report["notes"].append("bake took %.1f s; the progress picture is from %.1f s (frame %d)" % (took, t, frame))
    write("ui-bake-progress.png", left_column_crop(pic),
          "a bake in progress, %.1f s into %.1f s: the status-bar text and the frame being computed" % (t, took))
    yield from settle()


def shot_shape_keys():
    set_active_object("Cart Beast")
    area = area_of("PROPERTIES")
    area.spaces.active.context = "DATA"
    yield from settle(0.5)
    pic = screenshot("shape-keys")
    key = bpy.data.objects["Cart Beast"].data.shape_keys
    names = [k.name for k in key.key_blocks if k.name.startswith("ST_")] if key else []
    if not names:
        raise RuntimeError("the Cart Beast has no ST_ shape keys after the bake")
    x0, y0, x1, y1 = png_rect(area)
    write("ui-shape-keys.png", pic.crop(x0, y0, x1, y1),
          "Object Data properties of Cart Beast: the %d baked shape keys %s ... %s" % (len(names), names[0], names[-1]))


def deselect_all():
    for ob in bpy.context.view_layer.objects:
        ob.select_set(False)


def shot_playing(first=17, wanted=19):
    """Play from ``first``; the picture is taken once playback reaches ``wanted``."""
    area, region, ui_region = view3d()
    space = area.spaces.active
    space.show_region_ui = False
    deselect_all()
    scene = bpy.context.scene
    scene.frame_set(first)
    yield from settle()
    with override():
        bpy.ops.screen.animation_play()
    start = time.time()
    while scene.frame_current < wanted and time.time() - start < 20:
        yield 0.05
    frame = scene.frame_current
    pic = screenshot("playing")
    with override():
        bpy.ops.screen.animation_cancel(restore_frame=False)
    write("ui-playing.png", left_column_crop(pic), "the baked result playing in the camera view, frame %d" % frame)
    report["notes"].append("ui-playing.png: frame %d (playback reached it %.1f s after Play from frame %d)"
                           % (frame, time.time() - start, first))
    scene.frame_set(1)
    space.show_region_ui = True
    yield from settle()


def _frame_objects(r3d, names, elevation=58.0, azimuth=-28.0, margin=1.05):
    """Points a perspective view at the bounding box of ``names`` from ``elevation`` degrees
    above the floor (tilted), turned ``azimuth`` degrees about Z from the front view."""
    import math
    from mathutils import Euler

    corners = []
    for name in names:
        ob = bpy.data.objects[name]
        corners += [ob.matrix_world @ Vector(c) for c in ob.bound_box]
    lo = Vector(tuple(min(c[k] for c in corners) for k in range(3)))
    hi = Vector(tuple(max(c[k] for c in corners) for k in range(3)))
    r3d.view_perspective = "PERSP"
    r3d.view_rotation = Euler((math.radians(elevation), 0.0, math.radians(azimuth))).to_quaternion()
    r3d.view_location = (lo + hi) / 2
    r3d.view_distance = margin * max(hi.x - lo.x, hi.y - lo.y, 0.8 * (hi.z - lo.z))


def shot_strokes():
    """The 3D view split in two, the sidebars hidden, at the rest frame: the target on the left,
    the sources on the right, every stroke in its pair's colour. The last picture of the run (the
    window keeps the split)."""
    area, region, ui_region = view3d()
    area.spaces.active.show_region_ui = False
    deselect_all()
    bpy.context.scene.frame_set(1)
    with override(area, region):
        result = bpy.ops.screen.area_split(direction="VERTICAL", factor=0.5)
    if result != {"FINISHED"}:
        raise RuntimeError("splitting the 3D view returned %s" % result)
    yield from settle(0.5)
    views = sorted((a for a in window().screen.areas if a.type == "VIEW_3D"), key=lambda a: a.x)
    if len(views) != 2:
        raise RuntimeError("the split left %d 3D views" % len(views))
    groups = (["Cart Beast"], ["Walker", "Snake", "Wheel 2D"])
    for view, names in zip(views, groups):
        space = view.spaces.active
        space.show_region_ui = False
        _frame_objects(space.region_3d, names)
    yield from settle(1.0)
    pic = screenshot("strokes")
    x0, y0, _, y1 = png_rect(views[0])
    _, _, x1, _ = png_rect(views[1])
    write("ui-strokes.png", pic.crop(x0, y0, x1, y1),
          "the 3D view split in two at the rest frame: the Cart Beast (left) and the sources (right) with "
          "every pair's strokes in the pair's colour")


def shot_draw_stroke():
    """Press Draw under Target Stroke of 'front left leg', look from the creature's left side
    (Back view) and drag the pen along the leg, over the stroke the demo drew there."""
    scene = bpy.context.scene
    s = scene.sketch_transfer
    s.active_pair_index = pair_index("front left leg")
    pair = s.pairs[s.active_pair_index]
    ref = pair.target_stroke
    points = blender_versions.newest_stroke(ref.kind, ref.object, ref.layer, scene, s.rest_frame)
    if not points:
        raise RuntimeError("the front left leg has no target stroke to follow")
    area, region, ui_region = view3d()
    r3d = area.spaces.active.region_3d
    deselect_all()
    with override(area, region):
        bpy.ops.view3d.view_axis(type="BACK")
    centre = sum((Vector(p) for p in points), Vector()) / len(points)
    r3d.view_perspective = "ORTHO"
    r3d.view_location = centre
    r3d.view_distance = 3.6
    yield from settle()
    # the leg a third of the way across the part of the view the sidebar leaves free
    from bpy_extras.view3d_utils import region_2d_to_location_3d
    free = region.width - ui_region.width
    there = region_2d_to_location_3d(region, r3d, (0.33 * free, 0.5 * region.height), centre)
    r3d.view_location = centre + (centre - there)
    yield from settle()
    with override(area, region):
        result = bpy.ops.sketch_transfer.draw_stroke(which="TARGET")
    if result != {"FINISHED"}:
        raise RuntimeError("Draw (target) returned %s" % result)
    if scene.tool_settings.gpencil_paint.brush is None:
        skip("ui-draw-stroke.png", "this Blender has no grease-pencil brush: the pen draws nothing")
        with override(area, region):
            bpy.ops.object.mode_set(mode="OBJECT")
        return
    yield from open_panels(["SKETCH_TRANSFER_PT_pair"])
    from bpy_extras.view3d_utils import location_3d_to_region_2d
    h = window().height
    pen = []
    for p in points:
        xy = location_3d_to_region_2d(region, r3d, Vector(p))
        if xy is not None:
            pen.append((region.x + xy[0], h - 1 - (region.y + xy[1])))
    if len(pen) < 2:
        raise RuntimeError("the leg's stroke is not in the view")
    before = blender_versions.layer_stroke_count(ref.object, ref.layer, s.rest_frame)
    win = window()
    x, y = event_xy(*pen[0])
    win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    yield 0.1
    win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
    for a, b in zip(pen, pen[1:]):  # a dense pen path, as a hand gives
        for k in range(1, 5):
            x, y = event_xy(a[0] + (b[0] - a[0]) * k / 4, a[1] + (b[1] - a[1]) * k / 4)
            win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
    yield from settle(0.6)
    after = blender_versions.layer_stroke_count(ref.object, ref.layer, s.rest_frame)
    if after <= before:
        raise RuntimeError("the pen drew no stroke on layer %r (%d strokes before, %d after)"
                           % (ref.layer, before, after))
    # the Target Stroke box of the Active Pair beside the view
    head = SIDEBAR.headers["SKETCH_TRANSFER_PT_pair"] - SIDEBAR.header_height // 2
    scroll_sidebar(head - SIDEBAR.rect()[1])
    yield from settle(0.5)
    pic = screenshot("draw-stroke")
    x0, y0, x1, y1 = png_rect(area)
    write("ui-draw-stroke.png", pic.crop(x0, y0, x1, y1),
          "grease-pencil draw mode after Draw under Target Stroke of 'front left leg', Back view: the new stroke "
          "along the leg in the pair's colour (%d strokes on layer '%s' now)" % (after, ref.layer))
    scroll_sidebar(-2400)
    with override(area, region):
        bpy.ops.object.mode_set(mode="OBJECT")
    yield from settle()
    yield from close_panels(["SKETCH_TRANSFER_PT_pair"])


def shot_point_cloud():
    from sketch_transfer import targets
    scene = window().scene
    names = [g.target.name if g.target else "" for g in targets.slots(scene)]
    if "Serpent Points" not in names:
        skip("ui-point-cloud-scene.png", "demo.blend has no target 'Serpent Points'")
        return
    first = targets.active_index(scene)
    with override():
        bpy.ops.sketch_transfer.target_select(index=names.index("Serpent Points"))
    yield from settle(0.6)
    with override():
        result = bpy.ops.sketch_transfer.bind()
    if result != {"FINISHED"}:
        raise RuntimeError("Bind of the target Serpent Points returned %s" % result)
    set_active_object("Serpent Points")
    yield from settle()
    SIDEBAR.find_headers(screenshot("point-cloud-closed"))
    yield from open_panels(["SKETCH_TRANSFER_PT_pairs"])
    pic = screenshot("point-cloud")
    area = view3d()[0]
    x0, y0, x1, y1 = png_rect(area)
    write("ui-point-cloud-scene.png", pic.crop(x0, 0, x1, y1),
          "the scene's second target Serpent Points, bound, and its one pair 'serpent'")
    yield from close_panels(["SKETCH_TRANSFER_PT_pairs"])
    with override():
        bpy.ops.sketch_transfer.target_select(index=first)
    yield from settle()
    SIDEBAR.find_headers(screenshot("main-closed"))


def shot_preferences():
    area = view3d()[0]
    area.ui_type = "PREFERENCES"
    bpy.context.preferences.active_section = "ADDONS"
    bpy.context.window_manager.addon_search = "Sketch Transfer"
    yield from settle(0.8)
    pic = screenshot("preferences")
    area = area_of("PREFERENCES")
    x0, y0, x1, y1 = png_rect(area)
    write("ui-addon-preferences.png", pic.crop(x0, y0, x1, min(y1, y0 + 330)),
          "Preferences > Add-ons filtered to 'Sketch Transfer', the add-on enabled")
    area.ui_type = "VIEW_3D"
    yield from settle()


# ------------------------------------------------------------------------------------------------
# The drive
# ------------------------------------------------------------------------------------------------


def drive():
    yield 1.0
    if not bpy.data.filepath.endswith(".blend"):
        raise RuntimeError("open the demo's demo.blend first (scripts/screenshots.sh does)")
    area, region, ui_region = view3d()
    area.spaces.active.show_region_ui = True
    yield from settle(0.5)
    yield from pick_tab()
    if SIDEBAR_WIDTH:
        yield from widen_sidebar(SIDEBAR_WIDTH)
    report["notes"].append("the sidebar is %d pixels wide" % view3d()[2].width)
    yield from settle(0.5)
    shot_demo_opened()

    # every sub-panel closed (Ctrl+click on the main header toggles them all), then find them
    pic = screenshot("default-panels")
    x0, y0, x1, y1 = SIDEBAR.rect()
    top = next(r for r in runs(pic, SIDEBAR.column(), y0, y1) if r[1] - r[0] > 20)[0]
    yield from click(x0 + 140, top + 12, ctrl=True)
    yield from draws_during(0.5)
    if any(k in SUBPANELS for k in draws_during.last):
        raise RuntimeError("Ctrl+click on the main header left sub-panels open: %s" % draws_during.last)
    SIDEBAR.find_headers(screenshot("closed-panels"))

    yield from shot_panel()
    yield from shot_pairs()
    yield from shot_active_pair()
    yield from shot_keys()
    yield from shot_tall_subpanel("SKETCH_TRANSFER_PT_options", "ui-options", "the Options panel, Hole Rule = "
                                  "Keep Centroid, and the closed Advanced sub-panel", extra=SIDEBAR.header_height - 6)
    yield from shot_tall_subpanel("SKETCH_TRANSFER_PT_frames", "ui-frames", "the Frames panel: rest frame, scene range, "
                             "the output-frame summary")
    yield from shot_tall_subpanel("SKETCH_TRANSFER_PT_output", "ui-export", "the Output panel: Store As, Export FBX, "
                             "Export OBJ Sequence")
    yield from shot_import()
    yield from shot_clip_mask()
    yield from shot_bake_progress()
    yield from shot_shape_keys()
    yield from shot_playing()
    yield from shot_point_cloud()
    yield from shot_draw_stroke()
    yield from shot_preferences()
    yield from shot_strokes()


def finish():
    report["seconds"] = round(time.time() - STARTED, 1)
    shutil.rmtree(report.pop("scripts_dir", ""), ignore_errors=True)  # the add-on's temporary link
    if RESULT:
        with open(RESULT, "w") as fh:
            json.dump(report, fh, indent=1)
    print("[screenshots] drawn: %s" % report["drawn"], flush=True)
    if report["draw_errors"] or report["errors"]:
        print("[screenshots] FAILED: %s" % (report["errors"] + report["draw_errors"]), flush=True)
    bpy.ops.wm.quit_blender()


STARTED = time.time()
_steps = drive()


def tick():
    try:
        if time.time() - STARTED > TIME_LIMIT:
            raise RuntimeError("gave up after %.0f s" % TIME_LIMIT)
        return next(_steps)
    except StopIteration:
        pass
    except Exception as e:
        report["errors"].append("%s: %s" % (type(e).__name__, e))
        traceback.print_exc()
    finish()
    return None


bpy.app.timers.register(tick, first_interval=0.5, persistent=True)
