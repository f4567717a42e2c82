#!/usr/bin/env python3
"""Contact sheet of `relight geometry` overlays, for docs/img/overlays/.

Only photos that may be committed go on the committed sheet (../shared/README.md): astronaut,
obama, obama2, obama3, biden, 32bit. The kodim*, einstein and takeo overlays are derived images
of photos that may not be redistributed: look at them locally (pass --all and an output outside
the repository), never commit them.

usage: overlay_sheet.py RELIGHT_BINARY SHARED_DIR OUT.png [--all]
Needs Pillow (e.g. the /tmp venv of mediapipe_mesh.py).
"""
import os
import subprocess
import sys
import tempfile

from PIL import Image, ImageDraw

COMMITTABLE = ["astronaut.png", "obama.jpg", "obama2.jpg", "obama3.jpg", "biden.jpg", "32bit.png"]
RESTRICTED = ["kodim04.png", "kodim15.png", "kodim18.png", "einstein.jpg", "takeo.ppm"]
TILE_H = 360


def main():
    if len(sys.argv) < 4:
        print(__doc__, file=sys.stderr)
        return 2
    relight, shared, out = sys.argv[1:4]
    names = COMMITTABLE + (RESTRICTED if "--all" in sys.argv[4:] else [])
    tiles = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            d = os.path.join(tmp, name)
            r = subprocess.run([relight, "geometry", os.path.join(shared, "data/faces", name), "-o", d],
                               capture_output=True, text=True)
            if r.returncode != 0:
                print(f"{name}: exit {r.returncode}: {r.stderr.strip()}", file=sys.stderr)
                continue
            im = Image.open(os.path.join(d, "overlay.png")).convert("RGB")
            im = im.resize((max(1, round(im.width * TILE_H / im.height)), TILE_H), Image.LANCZOS)
            ImageDraw.Draw(im).text((6, 6), name, fill=(255, 255, 0))
            tiles.append(im)
    if not tiles:
        return 1
    width = sum(t.width for t in tiles) + 4 * (len(tiles) + 1)
    sheet = Image.new("RGB", (width, TILE_H + 8), (24, 24, 24))
    x = 4
    for t in tiles:
        sheet.paste(t, (x, 4))
        x += t.width + 4
    sheet.save(out, optimize=True)
    print(f"{len(tiles)} overlays -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
