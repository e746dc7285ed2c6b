#!/usr/bin/env python3
"""Plot ns per particle-step against the particle count from `hemosph bench --csv FILE`.

    python3 tools/plot_bench.py bench.csv docs/images/bench_scaling.png

Standard library only (no matplotlib on the build machines): the chart is drawn into an RGB raster
with a small bitmap font and written as a PNG with zlib. One line per thread count, solid with surface
tension on, dashed with it off (the off_ columns); the x axis is logarithmic.
"""
import csv
import math
import struct
import sys
import zlib

# 5 x 7 glyphs, rows top to bottom, '#' = ink.
FONT = {
    '0': [" ### ", "#   #", "#  ##", "# # #", "##  #", "#   #", " ### "],
    '1': ["  #  ", " ##  ", "  #  ", "  #  ", "  #  ", "  #  ", " ### "],
    '2': [" ### ", "#   #", "    #", "   # ", "  #  ", " #   ", "#####"],
    '3': ["#####", "   # ", "  #  ", "   # ", "    #", "#   #", " ### "],
    '4': ["   # ", "  ## ", " # # ", "#  # ", "#####", "   # ", "   # "],
    '5': ["#####", "#    ", "#### ", "    #", "    #", "#   #", " ### "],
    '6': ["  ## ", " #   ", "#    ", "#### ", "#   #", "#   #", " ### "],
    '7': ["#####", "    #", "   # ", "  #  ", " #   ", " #   ", " #   "],
    '8': [" ### ", "#   #", "#   #", " ### ", "#   #", "#   #", " ### "],
    '9': [" ### ", "#   #", "#   #", " ####", "    #", "   # ", " ##  "],
    '.': ["     ", "     ", "     ", "     ", "     ", " ##  ", " ##  "],
    '-': ["     ", "     ", "     ", " ### ", "     ", "     ", "     "],
    '/': ["     ", "    #", "   # ", "  #  ", " #   ", "#    ", "     "],
    '(': ["   # ", "  #  ", " #   ", " #   ", " #   ", "  #  ", "   # "],
    ')': [" #   ", "  #  ", "   # ", "   # ", "   # ", "  #  ", " #   "],
    ',': ["     ", "     ", "     ", "     ", " ##  ", "  #  ", " #   "],
    ':': ["     ", " ##  ", " ##  ", "     ", " ##  ", " ##  ", "     "],
    ' ': ["     "] * 7,
    'a': ["     ", "     ", " ### ", "    #", " ####", "#   #", " ####"],
    'b': ["#    ", "#    ", "# ## ", "##  #", "#   #", "#   #", "#### "],
    'c': ["     ", "     ", " ### ", "#    ", "#    ", "#   #", " ### "],
    'd': ["    #", "    #", " ## #", "#  ##", "#   #", "#   #", " ####"],
    'e': ["     ", "     ", " ### ", "#   #", "#####", "#    ", " ### "],
    'f': ["  ## ", " #  #", " #   ", "###  ", " #   ", " #   ", " #   "],
    'g': ["     ", " ####", "#   #", "#   #", " ####", "    #", " ### "],
    'h': ["#    ", "#    ", "# ## ", "##  #", "#   #", "#   #", "#   #"],
    'i': ["  #  ", "     ", " ##  ", "  #  ", "  #  ", "  #  ", " ### "],
    'k': ["#    ", "#    ", "#  # ", "# #  ", "##   ", "# #  ", "#  # "],
    'l': [" ##  ", "  #  ", "  #  ", "  #  ", "  #  ", "  #  ", " ### "],
    'm': ["     ", "     ", "## # ", "# # #", "# # #", "#   #", "#   #"],
    'n': ["     ", "     ", "# ## ", "##  #", "#   #", "#   #", "#   #"],
    'o': ["     ", "     ", " ### ", "#   #", "#   #", "#   #", " ### "],
    'p': ["     ", "     ", "#### ", "#   #", "#### ", "#    ", "#    "],
    'r': ["     ", "     ", "# ## ", "##  #", "#    ", "#    ", "#    "],
    's': ["     ", "     ", " ####", "#    ", " ### ", "    #", "#### "],
    't': [" #   ", " #   ", "###  ", " #   ", " #   ", " #  #", "  ## "],
    'u': ["     ", "     ", "#   #", "#   #", "#   #", "#  ##", " ## #"],
    'v': ["     ", "     ", "#   #", "#   #", "#   #", " # # ", "  #  "],
    'w': ["     ", "     ", "#   #", "#   #", "# # #", "# # #", " # # "],
    'x': ["     ", "     ", "#   #", " # # ", "  #  ", " # # ", "#   #"],
    'y': ["     ", "     ", "#   #", "#   #", " ####", "    #", " ### "],
    'z': ["     ", "     ", "#####", "   # ", "  #  ", " #   ", "#####"],
    'M': ["#   #", "## ##", "# # #", "# # #", "#   #", "#   #", "#   #"],
    'N': ["#   #", "#   #", "##  #", "# # #", "#  ##", "#   #", "#   #"],
}

WIDTH, HEIGHT = 800, 500
LEFT, RIGHT, TOP, BOTTOM = 80, 180, 40, 60
COLOURS = [(200, 30, 30), (30, 90, 200), (20, 150, 60), (150, 60, 170), (220, 130, 0)]


class Canvas:
    def __init__(self, w, h):
        self.w, self.h = w, h
        self.px = bytearray(b'\xff' * (w * h * 3))

    def dot(self, x, y, c, r=0):
        for yy in range(int(y) - r, int(y) + r + 1):
            for xx in range(int(x) - r, int(x) + r + 1):
                if 0 <= xx < self.w and 0 <= yy < self.h:
                    k = 3 * (yy * self.w + xx)
                    self.px[k:k + 3] = bytes(c)

    def line(self, x0, y0, x1, y1, c, width=1, dash=0):
        n = int(max(abs(x1 - x0), abs(y1 - y0))) + 1
        for s in range(n + 1):
            if dash and (s // dash) % 2:
                continue
            t = s / n
            self.dot(x0 + (x1 - x0) * t, y0 + (y1 - y0) * t, c, width // 2)

    def text(self, x, y, s, c=(0, 0, 0), scale=2):
        for ch in s:
            g = FONT.get(ch) or FONT.get(ch.lower()) or FONT[' ']
            for row, bits in enumerate(g):
                for col, b in enumerate(bits):
                    if b == '#':
                        for dy in range(scale):
                            for dx in range(scale):
                                self.dot(x + col * scale + dx, y + row * scale + dy, c)
            x += 6 * scale

    def png(self, path):
        raw = b''.join(b'\x00' + bytes(self.px[3 * self.w * y:3 * self.w * (y + 1)]) for y in range(self.h))

        def chunk(kind, data):
            return struct.pack('>I', len(data)) + kind + data + struct.pack('>I', zlib.crc32(kind + data) & 0xffffffff)
        with open(path, 'wb') as f:
            f.write(b'\x89PNG\r\n\x1a\n')
            f.write(chunk(b'IHDR', struct.pack('>IIBBBBB', self.w, self.h, 8, 2, 0, 0, 0)))
            f.write(chunk(b'IDAT', zlib.compress(raw, 9)))
            f.write(chunk(b'IEND', b''))


def label(n):
    return f"{n / 1e6:.2g}M" if n >= 0.95e6 else f"{n / 1e3:.3g}k" if n >= 1e3 else f"{n:g}"


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    series = {}  # (threads, tension) -> [(particles, ns)]
    with open(sys.argv[1], newline='') as f:
        for row in csv.DictReader(f):
            if 'tension' in row:  # one row per run (hemosph bench since the tenth session)
                if row['ns_per_particle_step'] and row['particles']:
                    series.setdefault((int(row['threads']), row['tension']), []).append(
                        (float(row['particles']), float(row['ns_per_particle_step'])))
                continue
            for prefix, tension in (('', 'on'), ('off_', 'off')):  # the older layout: off_ columns
                ns = row.get(prefix + 'ns_per_particle_step', '')
                n = row.get('off_particles' if prefix else 'particles', '')
                if ns and n:
                    series.setdefault((int(row['threads']), tension), []).append((float(n), float(ns)))
    if not series:
        sys.exit(f"{sys.argv[1]}: no rows")
    xs = [p for s in series.values() for p, _ in s]
    ys = [v for s in series.values() for _, v in s]
    lx0, lx1 = math.log10(min(xs)) - 0.1, math.log10(max(xs)) + 0.1
    y1 = max(ys) * 1.1
    step = 10 ** math.floor(math.log10(y1 / 4))
    step *= 5 if y1 / step > 20 else 2 if y1 / step > 8 else 1
    y1 = math.ceil(y1 / step) * step
    cv = Canvas(WIDTH, HEIGHT)
    pw, ph = WIDTH - LEFT - RIGHT, HEIGHT - TOP - BOTTOM

    def X(p):
        return LEFT + (math.log10(p) - lx0) / (lx1 - lx0) * pw

    def Y(v):
        return TOP + ph - v / y1 * ph
    grey, black = (215, 215, 215), (0, 0, 0)
    v = 0.0
    while v <= y1 + 1e-9:
        cv.line(LEFT, Y(v), LEFT + pw, Y(v), grey)
        s = f"{v:g}"
        cv.text(LEFT - 10 - 12 * len(s), Y(v) - 7, s)
        v += step
    for p in sorted(set(xs)):
        cv.line(X(p), TOP, X(p), TOP + ph, grey)
        s = label(p)
        cv.text(X(p) - 6 * len(s), TOP + ph + 10, s)
    cv.line(LEFT, TOP, LEFT, TOP + ph, black)
    cv.line(LEFT, TOP + ph, LEFT + pw, TOP + ph, black)
    cv.text(LEFT + pw // 2 - 100, HEIGHT - 25, "particles (log)")
    cv.text(10, 10, "ns per particle-step, dam break")
    threads = sorted({t for t, _ in series})
    ly = TOP + 10
    for (t, tension), pts in sorted(series.items(), key=lambda kv: (kv[0][0], kv[0][1] != 'on')):
        c = COLOURS[threads.index(t) % len(COLOURS)]
        dash = 0 if tension == 'on' else 6
        pts.sort()
        for (a, b), (cc, d) in zip(pts, pts[1:]):
            cv.line(X(a), Y(b), X(cc), Y(d), c, 3, dash)
        for a, b in pts:
            cv.dot(X(a), Y(b), c, 3)
        cv.line(LEFT + pw + 15, ly + 7, LEFT + pw + 45, ly + 7, c, 3, dash)
        cv.text(LEFT + pw + 52, ly, f"{t} thr {tension}", c)
        ly += 24
    cv.text(LEFT + pw + 15, ly + 6, "on/off: surface", (90, 90, 90), 1)
    cv.text(LEFT + pw + 15, ly + 16, "tension", (90, 90, 90), 1)
    cv.png(sys.argv[2])


if __name__ == '__main__':
    main()
