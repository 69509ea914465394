# SPDX-License-Identifier: GPL-3.0-or-later
"""A small log-log line plot written straight to PNG (zlib only: no numpy, no matplotlib here).

    write_png(path, panels, title)

panels: side-by-side plots, each {"xlabel", "ylabel", "series": [{"label", "points": [(x, y)],
"colour": (r, g, b), "marker": "square"|"diamond"|"triangle"|"circle", "hollow": bool, "line": bool}],
"hlines": [(y, label)] (dashed reference lines), "failed": [(x, colour)] (crosses on the top edge:
cases that did not finish), "failed_label"}. The legend goes under the axes. Text uses the 5x7
bitmap font below, drawn at 2x.
"""

import math
import struct
import zlib

# 5x7 glyphs (rows 0-6 above the baseline; rows 7-8 are descenders), '#' = ink.
_FONT_ROWS = {
    "0": ".###. #...# #..## #.#.# ##..# #...# .###.",
    "1": "..#.. .##.. ..#.. ..#.. ..#.. ..#.. .###.",
    "2": ".###. #...# ....# ...#. ..#.. .#... #####",
    "3": "##### ...#. ..#.. ...#. ....# #...# .###.",
    "4": "...#. ..##. .#.#. #..#. ##### ...#. ...#.",
    "5": "##### #.... ####. ....# ....# #...# .###.",
    "6": "..##. .#... #.... ####. #...# #...# .###.",
    "7": "##### ....# ...#. ..#.. .#... .#... .#...",
    "8": ".###. #...# #...# .###. #...# #...# .###.",
    "9": ".###. #...# #...# .#### ....# ...#. .##..",
    "A": ".###. #...# #...# ##### #...# #...# #...#",
    "B": "####. #...# #...# ####. #...# #...# ####.",
    "C": ".###. #...# #.... #.... #.... #...# .###.",
    "D": "###.. #..#. #...# #...# #...# #..#. ###..",
    "E": "##### #.... #.... ####. #.... #.... #####",
    "F": "##### #.... #.... ####. #.... #.... #....",
    "G": ".###. #...# #.... #.### #...# #...# .####",
    "H": "#...# #...# #...# ##### #...# #...# #...#",
    "I": ".###. ..#.. ..#.. ..#.. ..#.. ..#.. .###.",
    "J": "..### ...#. ...#. ...#. ...#. #..#. .##..",
    "K": "#...# #..#. #.#.. ##... #.#.. #..#. #...#",
    "L": "#.... #.... #.... #.... #.... #.... #####",
    "M": "#...# ##.## #.#.# #.#.# #...# #...# #...#",
    "N": "#...# #...# ##..# #.#.# #..## #...# #...#",
    "O": ".###. #...# #...# #...# #...# #...# .###.",
    "P": "####. #...# #...# ####. #.... #.... #....",
    "Q": ".###. #...# #...# #...# #.#.# #..#. .##.#",
    "R": "####. #...# #...# ####. #.#.. #..#. #...#",
    "S": ".#### #.... #.... .###. ....# ....# ####.",
    "T": "##### ..#.. ..#.. ..#.. ..#.. ..#.. ..#..",
    "U": "#...# #...# #...# #...# #...# #...# .###.",
    "V": "#...# #...# #...# #...# #...# .#.#. ..#..",
    "W": "#...# #...# #...# #.#.# #.#.# #.#.# .#.#.",
    "X": "#...# #...# .#.#. ..#.. .#.#. #...# #...#",
    "Y": "#...# #...# .#.#. ..#.. ..#.. ..#.. ..#..",
    "Z": "##### ....# ...#. ..#.. .#... #.... #####",
    "a": "..... ..... .###. ....# .#### #...# .####",
    "b": "#.... #.... #.##. ##..# #...# #...# ####.",
    "c": "..... ..... .###. #.... #.... #...# .###.",
    "d": "....# ....# .##.# #..## #...# #...# .####",
    "e": "..... ..... .###. #...# ##### #.... .###.",
    "f": "..##. .#..# .#... ###.. .#... .#... .#...",
    "g": "..... ..... .#### #...# #...# #...# .#### ....# .###.",
    "h": "#.... #.... #.##. ##..# #...# #...# #...#",
    "i": "..#.. ..... .##.. ..#.. ..#.. ..#.. .###.",
    "j": "...#. ..... ..##. ...#. ...#. ...#. ...#. #..#. .##..",
    "k": "#.... #.... #..#. #.#.. ##... #.#.. #..#.",
    "l": ".##.. ..#.. ..#.. ..#.. ..#.. ..#.. .###.",
    "m": "..... ..... ##.#. #.#.# #.#.# #.#.# #.#.#",
    "n": "..... ..... #.##. ##..# #...# #...# #...#",
    "o": "..... ..... .###. #...# #...# #...# .###.",
    "p": "..... ..... ####. #...# #...# #...# ####. #.... #....",
    "q": "..... ..... .#### #...# #...# #...# .#### ....# ....#",
    "r": "..... ..... #.##. ##..# #.... #.... #....",
    "s": "..... ..... .###. #.... .###. ....# ####.",
    "t": ".#... .#... ###.. .#... .#... .#..# ..##.",
    "u": "..... ..... #...# #...# #...# #..## .##.#",
    "v": "..... ..... #...# #...# #...# .#.#. ..#..",
    "w": "..... ..... #...# #...# #.#.# #.#.# .#.#.",
    "x": "..... ..... #...# .#.#. ..#.. .#.#. #...#",
    "y": "..... ..... #...# #...# #...# #...# .#### ....# .###.",
    "z": "..... ..... ##### ...#. ..#.. .#... #####",
    " ": "..... ..... ..... ..... ..... ..... .....",
    ".": "..... ..... ..... ..... ..... .##.. .##..",
    ",": "..... ..... ..... ..... .##.. .##.. ..#.. .#...",
    "-": "..... ..... ..... .###. ..... ..... .....",
    "+": "..... ..#.. ..#.. ##### ..#.. ..#.. .....",
    "(": "...#. ..#.. .#... .#... .#... ..#.. ...#.",
    ")": ".#... ..#.. ...#. ...#. ...#. ..#.. .#...",
    "/": "..... ....# ...#. ..#.. .#... #.... .....",
    ":": "..... .##.. .##.. ..... .##.. .##.. .....",
    "=": "..... ..... ##### ..... ##### ..... .....",
    "%": "##... ##..# ...#. ..#.. .#... #..## ...##",
    ">": ".#... ..#.. ...#. ....# ...#. ..#.. .#...",
    "<": "...#. ..#.. .#... #.... .#... ..#.. ...#.",
    "_": "..... ..... ..... ..... ..... ..... #####",
    "'": "..#.. ..#.. .#... ..... ..... ..... .....",
    "^": "..#.. .#.#. #...# ..... ..... ..... .....",
    "?": ".###. #...# ....# ...#. ..#.. ..... ..#..",
}
GLYPHS = {c: [row for row in rows.split()] for c, rows in _FONT_ROWS.items()}
GLYPH_W, GLYPH_H = 5, 9


class Canvas:
    def __init__(self, width, height, background=(255, 255, 255)):
        self.w, self.h = width, height
        self.px = bytearray(bytes(background) * (width * height))

    def set(self, x, y, c):
        if 0 <= x < self.w and 0 <= y < self.h:
            i = 3 * (y * self.w + x)
            self.px[i:i + 3] = bytes(c)

    def rect(self, x0, y0, x1, y1, c):
        x0, x1 = max(0, min(x0, x1)), min(self.w - 1, max(x0, x1))
        y0, y1 = max(0, min(y0, y1)), min(self.h - 1, max(y0, y1))
        row = bytes(c) * (x1 - x0 + 1)
        for y in range(y0, y1 + 1):
            i = 3 * (y * self.w + x0)
            self.px[i:i + len(row)] = row

    def line(self, x0, y0, x1, y1, c, width=1, dash=None):
        """Bresenham with a square pen; dash = (on, off) in pixels along the major axis."""
        x0, y0, x1, y1 = round(x0), round(y0), round(x1), round(y1)
        dx, dy = abs(x1 - x0), -abs(y1 - y0)
        sx, sy = (1 if x0 < x1 else -1), (1 if y0 < y1 else -1)
        err, step = dx + dy, 0
        r0, r1 = -(width // 2), (width - 1) // 2
        while True:
            if dash is None or step % (dash[0] + dash[1]) < dash[0]:
                self.rect(x0 + r0, y0 + r0, x0 + r1, y0 + r1, c)
            if x0 == x1 and y0 == y1:
                break
            e2 = 2 * err
            if e2 >= dy:
                err += dy
                x0 += sx
            if e2 <= dx:
                err += dx
                y0 += sy
            step += 1

    def marker(self, x, y, kind, c, size=6, hollow=False):
        x, y = round(x), round(y)
        for j in range(-size, size + 1):
            for i in range(-size, size + 1):
                if kind == "square":
                    d = max(abs(i), abs(j)) / size
                elif kind == "diamond":
                    d = (abs(i) + abs(j)) / (size * 1.3)
                elif kind == "triangle":  # pointing up
                    t = (j + size) / (2 * size)
                    d = max(abs(i) / (t * size + 0.5), abs(j) / size) if t > 0 else 2
                else:
                    d = math.hypot(i, j) / size
                if d <= 1 and (not hollow or d > 0.62):
                    self.set(x + i, y + j, c)

    def text(self, x, y, s, c=(0, 0, 0), scale=2, vertical=False):
        """Draws s with its top-left corner at (x, y); vertical = rotated 90 degrees counter-clockwise
        (reading bottom to top, (x, y) then the bottom-left corner)."""
        adv = (GLYPH_W + 1) * scale
        for k, ch in enumerate(s):
            rows = GLYPHS.get(ch, GLYPHS["?"])
            for gy, row in enumerate(rows):
                for gx, bit in enumerate(row):
                    if bit != "#":
                        continue
                    u, v = k * adv + gx * scale, gy * scale
                    if vertical:
                        self.rect(x + v, y - u - scale + 1, x + v + scale - 1, y - u, c)
                    else:
                        self.rect(x + u, y + v, x + u + scale - 1, y + v + scale - 1, c)

    @staticmethod
    def text_width(s, scale=2):
        return len(s) * (GLYPH_W + 1) * scale - scale

    def png(self):
        raw = b"".join(b"\x00" + bytes(self.px[3 * y * self.w:3 * (y + 1) * self.w]) for y in range(self.h))

        def chunk(kind, data):
            return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

        return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", self.w, self.h, 8, 2, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def _decades(lo, hi):
    return math.floor(math.log10(lo) + 1e-9), math.ceil(math.log10(hi) - 1e-9)


def _num_label(v):
    if v >= 1000:
        k = v / 1000
        return f"{k:g}k" if k < 1000 else f"{k / 1000:g}M"
    if v >= 1:
        return f"{v:g}"
    return f"{v:.10f}".rstrip("0")


def _panel(cv, x0, y0, w, h, panel):
    pts = [p for s in panel["series"] for p in s["points"] if p[0] > 0 and p[1] > 0]
    ys = [p[1] for p in pts] + [y for y, _ in panel.get("hlines", [])]
    xs = [p[0] for p in pts]
    if not pts:
        cv.text(x0 + 20, y0 + h // 2, "no data")
        return
    # x: 1-2-5 ticks inside a range padded by 25% each side; y: whole decades
    xlo, xhi = min(xs) / 1.5, max(xs) * 1.5
    ylo_d, yhi_d = _decades(min(ys) / 1.3, max(ys) * 1.3)  # keep the markers off the frame
    if yhi_d == ylo_d:
        yhi_d += 1
    lx0, lx1 = math.log10(xlo), math.log10(xhi)
    ly0, ly1 = ylo_d, yhi_d
    left, right, top, bottom = x0 + 90, x0 + w - 20, y0 + 40, y0 + h - 60 - panel.get("legend_h", 0)
    X = lambda v: left + (math.log10(v) - lx0) / (lx1 - lx0) * (right - left)  # noqa: E731
    Y = lambda v: bottom - (math.log10(v) - ly0) / (ly1 - ly0) * (bottom - top)  # noqa: E731
    grid, axis = (225, 225, 225), (0, 0, 0)
    for d in range(ly0, ly1 + 1):
        for m in range(1, 10):
            v = m * 10.0 ** d
            if d == ly1 and m > 1:
                break
            yy = round(Y(v))
            if m == 1:
                cv.line(left, yy, right, yy, grid)
                cv.line(left - 8, yy, left, yy, axis, 2)
                lab = _num_label(v)
                cv.text(left - 12 - cv.text_width(lab), yy - 7, lab)
            else:
                cv.line(left - 4, yy, left, yy, axis)
    for d in range(math.floor(lx0), math.ceil(lx1) + 1):
        for m in (1, 2, 5):
            v = m * 10.0 ** d
            if not xlo <= v <= xhi:
                continue
            xx = round(X(v))
            cv.line(xx, top, xx, bottom, grid)
            cv.line(xx, bottom, xx, bottom + 8, axis, 2)
            lab = _num_label(v)
            cv.text(xx - cv.text_width(lab) // 2, bottom + 14, lab)
    cv.line(left, top, left, bottom, axis, 2)
    cv.line(left, bottom, right, bottom, axis, 2)
    cv.line(left, top, right, top, axis)
    cv.line(right, top, right, bottom, axis)
    for yv, lab in panel.get("hlines", []):
        yy = round(Y(yv))
        cv.line(left, yy, right, yy, (150, 90, 0), 2, dash=(10, 6))
        cv.text(right - cv.text_width(lab) - 6, yy - 22, lab, (150, 90, 0))
    for s in panel["series"]:
        p = [(X(a), Y(b)) for a, b in s["points"] if a > 0 and b > 0]
        if s.get("line", True):
            for (ax, ay), (bx, by) in zip(p, p[1:]):
                cv.line(ax, ay, bx, by, s["colour"], 3)
        for ax, ay in p:
            cv.marker(ax, ay, s["marker"], s["colour"], 7, s.get("hollow", False))
    for k, (xv, colour) in enumerate(panel.get("failed", [])):  # crosses on the top edge: did not finish
        xx = round(X(xv)) + 20 * k - 10 * (len(panel["failed"]) - 1)
        cv.line(xx - 8, top + 4, xx + 8, top + 20, colour, 3)
        cv.line(xx - 8, top + 20, xx + 8, top + 4, colour, 3)
    xl = panel["xlabel"]
    cv.text((left + right) // 2 - cv.text_width(xl) // 2, bottom + 38, xl)
    yl = panel["ylabel"]
    cv.text(x0 + 12, (top + bottom) // 2 + cv.text_width(yl) // 2, yl, vertical=True)
    # legend under the axes, two columns
    entries = [(s["label"], s) for s in panel["series"]]
    if panel.get("failed"):
        entries.append((panel.get("failed_label", "x: did not finish"), None))
    col_w = max(cv.text_width(label) for label, _ in entries[0::2]) + 64
    ly = bottom + 70
    for i, (label, s) in enumerate(entries):
        lx, yy = left + (i % 2) * col_w, ly + 24 * (i // 2)
        if s is None:
            cv.line(lx + 10, yy - 7, lx + 26, yy + 7, (0, 0, 0), 3)
            cv.line(lx + 10, yy + 7, lx + 26, yy - 7, (0, 0, 0), 3)
        else:
            if s.get("line", True):
                cv.line(lx, yy, lx + 36, yy, s["colour"], 3)
            cv.marker(lx + 18, yy, s["marker"], s["colour"], 6, s.get("hollow", False))
        cv.text(lx + 46, yy - 7, label)


def legend_height(panels):
    rows = max((len(p["series"]) + (1 if p.get("failed") else 0) + 1) // 2 for p in panels)
    return 24 * rows + 20


def write_png(path, panels, title, panel_w=800, panel_h=560):
    extra = legend_height(panels)
    cv = Canvas(panel_w * len(panels), panel_h + extra + 50)
    cv.text(20, 14, title, scale=3)
    for i, panel in enumerate(panels):
        _panel(cv, i * panel_w, 50, panel_w, panel_h + extra, dict(panel, legend_h=extra))
    with open(path, "wb") as f:
        f.write(cv.png())


if __name__ == "__main__":
    # python3 bench/plot.py OUT.png: a sample plot with every glyph, to check the rasterizer.
    import sys
    sample = [{"xlabel": "target vertices", "ylabel": "seconds", "hlines": [(1.5, "goal 1.5 s")],
               "series": [{"label": "slope 1", "points": [(2e4, 0.1), (9e4, 0.45), (3.5e5, 1.75)],
                           "colour": (31, 119, 180), "marker": "square"},
                          {"label": "slope 1.5, hollow", "points": [(2e4, 0.02), (9e4, 0.19), (3.5e5, 1.5)],
                           "colour": (214, 39, 40), "marker": "diamond", "hollow": True},
                          {"label": "triangle / circle", "points": [(2e4, 3), (3.5e5, 30)],
                           "colour": (44, 160, 44), "marker": "triangle"}]},
              {"xlabel": "".join(sorted(GLYPHS))[:60], "ylabel": "ABCDEFGHIJ abcdefghij", "hlines": [],
               "series": [{"label": "circle", "points": [(1e3, 1e-3), (1e6, 1e2)], "colour": (120, 120, 120),
                           "marker": "circle"}]}]
    write_png(sys.argv[1] if len(sys.argv) > 1 else "/tmp/plot-sample.png", sample,
              "Sample: 0123456789 (x) -> y, 16 ms, 1.5 s, 42% <= ?")
