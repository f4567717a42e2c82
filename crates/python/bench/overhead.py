"""What Python adds to relighting one photo: ``Relighter.rotate`` called from Python (the
array copied in, the work without the GIL, the result handed to numpy) against the same work
done by the Rust library alone (``Relighter._bench_library``: from the photo already in memory
to the relit photo encoded in its layout, what a Rust program calling `relight` does), both in
this process, interleaved run by run so that a busy machine slows both alike.

    python crates/python/bench/overhead.py [--photo PATH] [--runs N] [--yaw DEG]

The photo defaults to ../shared/data/faces/obama.jpg (1137×910, 1.03 MP), else the sample photo
scaled to 1024×1024. Prints the median of each and the overhead in percent (the target: ≤ 5 %).
Build the module in release (``pip install ./crates/python``) before measuring.
"""

import argparse
import os
import pathlib
import statistics
import sys
import time

import numpy as np

import relight

REPO = pathlib.Path(__file__).resolve().parents[3]


def default_photo():
    shared = pathlib.Path(os.environ.get("RELIGHT_SHARED", REPO.parent / "shared"))
    p = shared / "data/faces/obama.jpg"
    if p.exists():
        return relight.read(p), str(p)
    img = relight.read(REPO / "data/astronaut.png")
    return np.repeat(np.repeat(img, 2, axis=0), 2, axis=1), "data/astronaut.png scaled 2x"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--photo")
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--yaw", type=float, default=30.0)
    args = ap.parse_args()
    if args.photo:
        img, name = relight.read(args.photo), args.photo
    else:
        img, name = default_photo()
    r = relight.Relighter()
    r.load_models()
    # Warm-up: first-touch page faults, the person matte's lazy parts, caches.
    r.rotate(img, yaw=args.yaw)
    r._bench_library(img, args.yaw, 1)
    py, rs = [], []
    for _ in range(args.runs):
        t = time.perf_counter()
        r.rotate(img, yaw=args.yaw)
        py.append(time.perf_counter() - t)
        rs.append(r._bench_library(img, args.yaw, 1)[0])
    mp = img.shape[0] * img.shape[1] / 1e6
    py_ms, rs_ms = statistics.median(py) * 1e3, statistics.median(rs) * 1e3
    print(f"photo: {name}, {img.shape[1]}x{img.shape[0]} ({mp:.2f} MP), rotate yaw {args.yaw:g}, {args.runs} runs each, interleaved")
    print(f"Rust library alone: median {rs_ms:.1f} ms (min {min(rs) * 1e3:.1f})")
    print(f"from Python:        median {py_ms:.1f} ms (min {min(py) * 1e3:.1f})")
    print(f"Python adds {100 * (py_ms / rs_ms - 1):+.1f} % (median / median; ratio {py_ms / rs_ms:.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
