#!/usr/bin/env python3
"""Contact sheet of `relight geometry` overlays, for docs/img/overlays/.

Only photos that may be committed go on the committed sheet (../shared/README.md): astronaut,
obama, obama2, obama3, biden, 32bit. The kodim*, einstein and takeo overlays are derived images
of photos that may not be redistributed: look at them locally (pass --all and an output outside
the repository), never commit them.

usage: overlay_sheet.py RELIGHT_BINARY SHARED_DIR OUT.png [--all]
Needs Pillow (e.g. the /tmp venv of mediapipe_mesh.py).
"""
import json
import os
import subprocess
import sys
import tempfile

from PIL import Image, ImageDraw

COMMITTABLE = ["astronaut.png", "obama.jpg", "obama2.jpg", "obama3.jpg", "biden.jpg", "32bit.png"]
RESTRICTED = ["kodim04.png", "kodim15.png", "kodim18.png", "einstein.jpg", "takeo.ppm"]
TILE_H = 300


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
            with open(os.path.join(d, "landmarks.json")) as f:
                faces = json.load(f)["faces"]
            # One tile per face: its box with a third of a box of margin, so the mesh can be
            # judged (on a full photo a face is a few dozen pixels of the sheet).
            for i, face in enumerate(faces):
                x, y, w, h = face["bbox"]
                m = max(w, h) / 3
                box = (int(max(0, x - m)), int(max(0, y - m)),
                       int(min(im.width, x + w + m)), int(min(im.height, y + h + m)))
                t = im.crop(box)
                t = t.resize((max(1, round(t.width * TILE_H / t.height)), TILE_H), Image.LANCZOS)
                ImageDraw.Draw(t).text((6, 6), f"{name} face {i} ({w:.0f} px)", fill=(255, 255, 0))
                tiles.append(t)
    if not tiles:
        return 1
    per_row = 4
    rows = [tiles[i:i + per_row] for i in range(0, len(tiles), per_row)]
    width = max(sum(t.width for t in r) + 4 * (len(r) + 1) for r in rows)
    sheet = Image.new("RGB", (width, len(rows) * (TILE_H + 4) + 4), (24, 24, 24))
    for j, r in enumerate(rows):
        x = 4
        for t in r:
            sheet.paste(t, (x, 4 + j * (TILE_H + 4)))
            x += t.width + 4
    sheet.save(out, optimize=True)
    print(f"{len(tiles)} faces -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
