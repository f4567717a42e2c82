#!/usr/bin/env python3
"""`relight batch` as a Ray Data pipeline: the same photos, the same outputs, the same report.

Every photo is relit on its own (the library is stateless per photo), so a batch is a map over a
list of paths: ``ray.data.from_items`` of the photos, ``map_batches`` with a callable class, an
actor pool of one actor per core, each actor holding one ``relight.Relighter`` (the face models
loaded once, in the actor's constructor). An actor reads a photo, relights it and writes it
atomically with ``relight.write(out, image, like=input)`` (the input's ICC profile, EXIF and
format, as the CLI writes them), and returns the photo's report row; the driver appends the rows
to the JSON-lines report as they arrive. A photo that fails is reported with its error and the
run goes on, as with ``relight batch``. The outputs, their names and the report's keys are those
of ``relight batch`` with the same inputs and flags (crates/cli/src/cmd/batch.rs)::

    relight batch photos/ --light key.json -o relit/
    python examples/python/ray_batch.py photos/ --light key.json -o relit/      # the same files

Each mode is the batch's: ``--light`` is ``Relighter.apply(..., intensity="auto")``, ``--yaw``
``Relighter.rotate``, ``--augment N --seed S`` ``Relighter.augment(..., name=<relative path>)``
(``NAME-augKK.EXT``), and ``--from REF`` estimates the reference's light once (back ``none``)
and gives it to every face with ``Relighter.relight`` — what ``Relighter.transfer`` does, without
analyzing the reference again for every photo. The report's numbers are the same float32 values,
written as their shortest decimals (an exponent may read ``1e-05`` where the CLI writes ``1e-5``).

Running it on one machine
-------------------------
Install the package and Ray (``pip install ./crates/python 'ray[data]'``), then::

    python examples/python/ray_batch.py photos/ --light docs/examples/rembrandt.json -o relit/
    python examples/python/ray_batch.py --manifest list.txt --yaw 30 -o turned/ --skip-existing
    python examples/python/ray_batch.py photos/ --from ref.jpg -o matched/ --num-cpus 8
    python examples/python/ray_batch.py photos/ --augment 8 --seed 7 -o train/

Without ``--address`` it starts a local Ray (``ray.init(num_cpus=--num-cpus or all cores)``,
no dashboard) and runs one actor per CPU (``--concurrency``). ``--skip-existing`` resumes an
interrupted run (photos whose outputs all exist are reported with ``skipped: true`` and not
relit), ``--force`` overwrites, ``--shard I/N`` keeps the photos of one shard as batch does.

To check it against the CLI and compare their speed, ``--compare-cli path/to/relight`` runs
``relight batch`` with the same inputs and flags into ``OUTDIR.cli`` afterwards, prints both
rates and their ratio, and checks that every file the CLI wrote is in OUTDIR byte for byte (it
exits with 4 otherwise). ``--repeat K`` processes every photo K times (as ``copyNN/<name>`` in a
temporary folder that both runs take as their input), for a rate measured over more photos than
a test folder has. The copies are hard links (or copies), not symbolic links: batch takes a
file once however many links lead to it.

Exit status: 0; 1 when some photos failed (as ``relight batch``); 2 for a usage error or a run
that could not start; 3 when the Ray run itself stopped part way; 4 when ``--compare-cli`` found
a difference.

On a cluster
------------
* Start Ray on every machine: ``ray start --head`` on one, ``ray start --address=HEAD:6379`` on
  the others (or use a managed Ray / KubeRay cluster), and run this script on the head with
  ``--address auto`` (``ray.init(address="auto")``). Every node needs the ``relight`` package
  installed (or a ``runtime_env`` that installs it).
* One actor per core: ``--concurrency`` defaults to the cluster's CPU count and each actor takes
  one CPU (``num_cpus=1``) and runs the library on one thread (``RAYON_NUM_THREADS=1``, as
  ``relight batch --jobs N`` runs N photos on N threads). Memory per actor is about 12 bytes a
  pixel of the largest photo, times ``--batch-size``, plus the models (~10 MB).
* The photos, OUTDIR and ``--env-dir``'s environments must be paths every node sees (the driver
  also looks at OUTDIR for ``--skip-existing``; the lighting file and the ``--from`` reference
  are read once by the driver and sent to the actors as coefficients): a shared file system
  (NFS, Lustre, EFS...) works as it is.
  ``relight.read`` and ``relight.write`` take local paths only; for object storage (``s3://``,
  ``gs://``) an actor would have to download each photo to a local temporary file (e.g. with
  ``pyarrow.fs.FileSystem.from_uri`` and ``copy_files``), relight it there, and upload the
  output after ``relight.write`` — this script does not do that.
* The driver holds the list of photos; for millions of photos, split the manifest and run one
  pipeline per part (or one per ``--shard I/N``), each with its own ``--report``, and
  concatenate the JSON-lines reports.
* A Python exception (any error of the module, a Rust panic included) is caught per photo and
  reported, and the run goes on. An actor whose process dies (killed for memory, or a crash in
  native code) is restarted by Ray and its photos are tried again, twice
  (``max_task_retries=2``); a photo that kills its actor three times stops the run, with the
  report kept up to that point (Ray Data's own default would retry it forever).
"""

import argparse
import functools
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings

# The extensions relight batch picks up in folders (batch.rs PHOTO_EXTENSIONS).
PHOTO_EXTENSIONS = {
    "jpg", "jpeg", "png", "webp", "tif", "tiff", "pnm", "pgm", "ppm", "pbm", "gif",
}

# The keys of a relight batch report line, in its order.
REPORT_KEYS = (
    "input", "outputs", "faces", "coefficients", "repair_share", "time_ms", "skipped", "error",
)

EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_STOPPED = 3
EXIT_MISMATCH = 4


class BatchError(Exception):
    """A run that cannot start (bad inputs or flags): batch's `bail!`."""


class RunStopped(Exception):
    """The pipeline itself failed part way (e.g. a photo that kept killing its actor)."""


class PhotoError(Exception):
    """A photo's failure outside the module, already worded for the report."""


# ---------------------------------------------------------------------------------------------
# Which photos, under which names (batch.rs `collect`, `relative_name`, `output_path`)
# ---------------------------------------------------------------------------------------------


def is_photo(path):
    ext = os.path.splitext(path)[1][1:]
    return ext.lower() in PHOTO_EXTENSIONS


def has_glob_chars(s):
    return any(c in s for c in "*?[")


def relative_name(p):
    """A path given directly is mirrored as it is when it has only normal parts (and `.`);
    an absolute path or one with `..` is mirrored as its file name."""
    parts = p.split("/")
    safe = not p.startswith("/") and ".." not in parts
    if safe:
        return p
    name = os.path.basename(p.rstrip("/"))
    return name if name not in ("", "..") else p


def path_key(p):
    """A path as Rust compares paths: by its components (`a/b` sorts before `a.b`), a leading
    `/` or `.` being components of their own and other `.`s and repeated `/`s ignored."""
    key = [(3, c) for c in p.split("/") if c not in ("", ".")]
    if p.startswith("/"):
        return [(0, "")] + key
    if p == "." or p.startswith("./"):
        return [(1, "")] + key
    return key


def canonical(p):
    """Rust's `fs::canonicalize`, or the path itself where that fails (as batch falls back)."""
    try:
        return os.path.realpath(p, strict=True)
    except (OSError, ValueError):
        return p


def walk_folder(root, exclude):
    """The photos of a folder, recursively (symbolic links followed), with their paths."""
    out = []

    def onerror(e):
        raise BatchError(f"reading folder {root}: {e.strerror or e}")

    for dirpath, dirnames, filenames in os.walk(root, followlinks=True, onerror=onerror):
        if exclude is not None:
            dirnames[:] = [
                d for d in dirnames if canonical(os.path.join(dirpath, d)) != exclude
            ]
        dirnames.sort()
        for f in sorted(filenames):
            path = os.path.join(dirpath, f)
            if os.path.isfile(path) and is_photo(path):
                out.append(path)
    return out


def collect(inputs, manifest, exclude):
    """The photos to process: a sorted, de-duplicated list of {path, rel}."""
    items = {}  # canonical path -> (rel, path); the first one given wins

    def add(path, rel):
        items.setdefault(canonical(path), (rel, path))

    manifests = [manifest] if manifest else []
    for inp in inputs:
        if inp.startswith("@"):
            manifests.append(inp[1:])
        elif has_glob_chars(inp):
            import glob

            n = 0
            for path in sorted(glob.glob(inp, recursive=True)):
                if os.path.isfile(path):
                    add(path, relative_name(path))
                    n += 1
            if n == 0:
                raise BatchError(f"`{inp}` matches no file")
        elif os.path.isdir(inp):
            for path in walk_folder(inp, exclude):
                add(path, path[len(inp):].lstrip("/"))
        elif os.path.isfile(inp):
            add(inp, relative_name(inp))
        else:
            raise BatchError(f"{inp}: no such file or folder")
    for m in manifests:
        try:
            with open(m, encoding="utf-8") as f:
                text = f.read()
        except (OSError, UnicodeDecodeError) as e:
            raise BatchError(f"reading manifest {m}: {getattr(e, 'strerror', None) or e}")
        base = os.path.dirname(m)
        for lineno, line in enumerate(text.split("\n")):
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            path = line if os.path.isabs(line) else os.path.join(base, line)
            if not os.path.isfile(path):
                raise BatchError(f"{m} line {lineno + 1}: {path}: no such file")
            # `relative_name` keeps `../x.jpg` (and absolute paths) from being mirrored outside OUTDIR.
            add(path, relative_name(line))
    found = sorted(items.values(), key=lambda rp: (path_key(rp[0]), path_key(rp[1])))
    for (rel_a, path_a), (rel_b, path_b) in zip(found, found[1:]):
        if path_key(rel_a) == path_key(rel_b):
            raise BatchError(
                f"{path_a} and {path_b} would both be written as {rel_a}: give their folders instead"
            )
    return [{"path": p, "rel": r} for r, p in found]


def fnv1a(data):
    h = 0xCBF29CE484222325
    for b in data:
        h ^= b
        h = (h * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def parse_shard(s):
    try:
        i, n = (int(x.strip()) for x in s.split("/", 1))
    except ValueError:
        raise argparse.ArgumentTypeError(f"`{s}`: expected I/N, e.g. 0/4")
    if n == 0 or i >= n or i < 0:
        raise argparse.ArgumentTypeError(f"`{s}`: need 0 <= I < N")
    return i, n


def output_path(outdir, rel, variant):
    """OUTDIR/rel, with -augKK before the extension for augmentation variants."""
    out = os.path.join(outdir, rel)
    if variant is None:
        return out
    head, name = os.path.split(out)
    stem, ext = os.path.splitext(name)
    return os.path.join(head, f"{stem}-aug{variant:02d}{ext}")


# ---------------------------------------------------------------------------------------------
# The work of one photo, in an actor
# ---------------------------------------------------------------------------------------------


def report_schema():
    import pyarrow as pa

    return pa.schema(
        [
            ("input", pa.string()),
            ("outputs", pa.list_(pa.string())),
            ("faces", pa.int64()),
            ("coefficients", pa.list_(pa.list_(pa.list_(pa.float32())))),
            ("repair_share", pa.list_(pa.float32())),
            ("time_ms", pa.float64()),
            ("skipped", pa.bool_()),
            ("error", pa.string()),
        ]
    )


def error_message(e, path):
    """The report's `error` for an exception, worded as relight batch words it."""
    import relight

    if isinstance(e, relight.Error):
        msg = str(e)
        # The module does not know the file an array came from; batch names it.
        if isinstance(e, relight.NoFaceError) and msg == "no face found in the image":
            msg = f"no face found in {path}"
        return msg.replace("(pass force=True to overwrite)", "(use --force to overwrite)")
    if isinstance(e, OSError) and e.strerror:
        where = f"{e.filename}: " if e.filename else ""
        return f"{where}{e.strerror} (os error {e.errno})"
    return f"{type(e).__name__}: {e}"


class RelightActor:
    """One per core: a Relighter with its models loaded once; relights, writes and reports."""

    def __init__(self, mode, options, skip_existing, force, threads):
        # The library's own parallelism: one thread per actor (one actor per core), set before
        # the library first starts its thread pool.
        os.environ["RAYON_NUM_THREADS"] = str(threads)
        import numpy as np
        import relight

        self.relight = relight
        self.mode = mode
        self.options = options
        self.skip_existing = skip_existing
        self.force = force
        self.relighter = relight.Relighter()
        self.relighter.load_models()
        if mode["kind"] in ("light", "from"):
            self.sh = np.asarray(mode["sh"], dtype=np.float32)

    def _relight(self, img, rel):
        """The relit images (one, or one per variant) and the module's report."""
        r, m, o = self.relighter, self.mode, self.options
        if m["kind"] == "light":
            out, rep = r.apply(img, self.sh, intensity="auto", report=True, **o)
            return [out], rep
        if m["kind"] == "from":
            # batch --from: the reference's light, estimated once, is each face's target
            # (eq. 13 with nothing kept: target::transferred = the reference's map).
            out, rep = r.relight(img, self.sh, report=True, **o)
            return [out], rep
        if m["kind"] == "yaw":
            out, rep = r.rotate(img, yaw=m["yaw"], report=True, **o)
            return [out], rep
        outs, rep = r.augment(
            img, m["n"], seed=m["seed"], name=rel, environments=m["environments"],
            report=True, **o,
        )
        return list(outs), rep

    def _one(self, item):
        start = time.perf_counter()
        path, rel, outputs = item["path"], item["rel"], list(item["outputs"])
        row = {
            "input": path, "outputs": [], "faces": 0, "coefficients": [], "repair_share": [],
            "time_ms": 0.0, "skipped": False, "error": None,
        }
        done = []
        try:
            img = self.relight.read(path)
            images, rep = self._relight(img, rel)
            # With --skip-existing a variant already written is kept, as batch keeps it (batch
            # also leaves it out of the work and of repair_share; augment() makes them all).
            for out, image in zip(outputs, images):
                if self.skip_existing and os.path.exists(out):
                    done.append(out)
                    continue
                parent = os.path.dirname(out)
                if parent:
                    try:
                        os.makedirs(parent, exist_ok=True)
                    except OSError as e:
                        raise PhotoError(
                            f"creating {parent}: {e.strerror} (os error {e.errno})"
                        ) from None
                self.relight.write(out, image, like=path, force=self.force)
                done.append(out)
            row["faces"] = int(rep["faces"])
            row["coefficients"] = rep["coefficients"]
            row["repair_share"] = [float(s) for s in rep["repair_share"]]
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException as e:  # noqa: B036 - a Rust panic is a BaseException
            row["error"] = str(e) if isinstance(e, PhotoError) else error_message(e, path)
            print(f"relight: {path}: {row['error']}", file=sys.stderr, flush=True)
        row["outputs"] = done
        row["time_ms"] = (time.perf_counter() - start) * 1e3
        return row

    def __call__(self, batch):
        import pyarrow as pa

        rows = [self._one(item) for item in batch.to_pylist()]
        return pa.Table.from_pylist(rows, schema=report_schema())


# ---------------------------------------------------------------------------------------------
# The driver
# ---------------------------------------------------------------------------------------------


def f32(x):
    """The shortest decimal that reads back as the same float32 (as the CLI's report prints it)."""
    import numpy as np

    v = np.float32(x)
    if not np.isfinite(v):
        return None
    return float(str(v))


def report_line(row):
    """A report row as relight batch writes it: its keys in order, float32 numbers short."""
    line = {k: row[k] for k in REPORT_KEYS}
    line["coefficients"] = [
        [[f32(c) for c in rgb] for rgb in face] for face in (row["coefficients"] or [])
    ]
    line["repair_share"] = [f32(s) for s in (row["repair_share"] or [])]
    line["outputs"] = list(row["outputs"] or [])
    return json.dumps(line, separators=(",", ":"), ensure_ascii=False)


def parse_args(argv):
    p = argparse.ArgumentParser(
        description="relight batch as a Ray Data pipeline (see the module docstring).",
    )
    p.add_argument("inputs", nargs="*", metavar="INPUT",
                   help="photos: files, folders (recursive), glob patterns or @MANIFEST")
    p.add_argument("--manifest", metavar="FILE",
                   help="one photo path per line, relative to the manifest's folder; '#' comments")
    mode = p.add_mutually_exclusive_group(required=True)
    mode.add_argument("--light", metavar="FILE", help="a lighting file or .hdr/.exr environment")
    mode.add_argument("--from", dest="ref", metavar="REF", help="copy this face photo's light")
    mode.add_argument("--yaw", metavar="DEG", help="turn each estimated light")
    mode.add_argument("--augment", type=int, metavar="N", help="N random relit variants a photo")
    p.add_argument("--seed", type=int, default=0, help="seed of --augment")
    p.add_argument("--env-dir", metavar="DIR", help=".hdr/.exr environments for --augment")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR")
    p.add_argument("--report", metavar="FILE", help="JSON-lines report (OUTDIR/report.jsonl)")
    over = p.add_mutually_exclusive_group()
    over.add_argument("--skip-existing", action="store_true",
                      help="skip photos whose outputs all exist")
    over.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--shard", type=parse_shard, metavar="I/N")
    p.add_argument("--back", choices=["dark", "auto", "symmetric", "none", "light"],
                   help="the light behind the face (default none with --from, dark otherwise)")
    p.add_argument("--region", default="face", choices=["face", "head", "person"])
    p.add_argument("--repair", default="auto", choices=["auto", "on", "off"])
    p.add_argument("--albedo-bound", default="0.99", metavar="Q|off")
    # Ray
    p.add_argument("--address", help="an existing Ray cluster (e.g. auto); default: start one here")
    p.add_argument("--num-cpus", type=int, help="CPUs of the local Ray (default: all cores)")
    p.add_argument("--concurrency", type=int, help="actors (default: Ray's CPU count)")
    p.add_argument("--batch-size", type=int, default=8,
                   help="photos a call to an actor (1-64; default 8: measured on 2 cores, 1 photo a "
                        "call lost a fifth of the rate to Ray's per-call cost)")
    p.add_argument("--threads-per-actor", type=int, default=1,
                   help="the library's threads in an actor (RAYON_NUM_THREADS)")
    p.add_argument("--progress", action="store_true", help="show Ray Data's progress bars")
    # Checks
    p.add_argument("--compare-cli", metavar="RELIGHT_BIN",
                   help="also run `RELIGHT_BIN batch` into OUTDIR.cli and compare")
    p.add_argument("--repeat", type=int, default=1, metavar="K",
                   help="process every photo K times (as copyNN/<name>), to measure a rate")
    a = p.parse_args(argv)
    if not a.inputs and not a.manifest:
        p.error("give photos: INPUT... and/or --manifest FILE")
    if a.yaw is not None:
        try:
            a.yaw_deg = float(a.yaw)
        except ValueError:
            p.error(f"--yaw: `{a.yaw}` is not a number of degrees")
        if not math.isfinite(a.yaw_deg):
            p.error("--yaw must be a finite number of degrees")
    if a.augment is not None and a.augment < 1:
        p.error("--augment needs N >= 1")
    if a.repeat < 1:
        p.error("--repeat needs K >= 1")
    if not 1 <= a.batch_size <= 64:
        p.error("--batch-size: expected 1 to 64")
    if a.albedo_bound.lower() == "off":
        a.albedo = None
    else:
        try:
            a.albedo = float(a.albedo_bound)
        except ValueError:
            p.error(f"--albedo-bound: `{a.albedo_bound}`: expected a quantile or off")
    return a


def mode_flags(a):
    """The flags of this run for `relight batch` (everything but the inputs and -o)."""
    f = []
    if a.light is not None:
        f += ["--light", a.light]
    elif a.ref is not None:
        f += ["--from", a.ref]
    elif a.yaw is not None:
        f += ["--yaw", a.yaw]
    else:
        f += ["--augment", str(a.augment), "--seed", str(a.seed)]
        if a.env_dir:
            f += ["--env-dir", a.env_dir]
    if a.back:
        f += ["--back", a.back]
    f += ["--region", a.region, "--repair", a.repair, "--albedo-bound", a.albedo_bound]
    if a.skip_existing:
        f.append("--skip-existing")
    if a.force:
        f.append("--force")
    if a.shard:
        f += ["--shard", f"{a.shard[0]}/{a.shard[1]}"]
    return f


def resolve_mode(a):
    """What to do to every photo, resolved once by the driver (as batch's `resolve_mode`)."""
    import relight

    if a.light is not None:
        try:
            sh = relight.Lighting(a.light).sh
        except relight.Error as e:
            raise BatchError(f"reading lighting {a.light}: {e}")
        return {"kind": "light", "sh": sh.tolist()}, "dark"
    if a.ref is not None:
        r = relight.Relighter()
        back = a.back or "none"
        try:
            faces = r.estimate(relight.read(a.ref), back=back)
        except relight.Error as e:
            raise BatchError(error_message(e, a.ref))
        if not faces:
            raise BatchError(f"no face found in {a.ref}")
        if len(faces) > 1:
            print(f"relight: {a.ref} has {len(faces)} faces; copying the light of face 0 "
                  "(the largest)", file=sys.stderr)
        return {"kind": "from", "sh": faces[0].sh.tolist()}, "none"
    if a.yaw is not None:
        return {"kind": "yaw", "yaw": a.yaw_deg}, "dark"
    envs = []
    if a.env_dir:
        try:
            names = os.listdir(a.env_dir)
        except OSError as e:
            raise BatchError(f"reading {a.env_dir}: {e.strerror}")
        envs = sorted(
            os.path.join(a.env_dir, n) for n in names
            if os.path.splitext(n)[1].lower() in (".hdr", ".exr")
        )
        if not envs:
            raise BatchError(f"{a.env_dir} holds no .hdr or .exr environment")
    return {"kind": "augment", "n": a.augment, "seed": a.seed, "environments": envs}, "dark"


def make_repeat_folder(items, k):
    """K copies of every photo as copyNN/<rel> in a temporary folder. Hard links (or copies
    where a link cannot be made), not symbolic links: batch de-duplicates its inputs by their
    canonical path, which would fold symbolic links back into one photo."""
    root = tempfile.mkdtemp(prefix="relight-ray-repeat-")
    width = max(2, len(str(k - 1)))
    for i in range(k):
        for it in items:
            dst = os.path.join(root, f"copy{i:0{width}d}", it["rel"])
            os.makedirs(os.path.dirname(dst), exist_ok=True)
            try:
                os.link(os.path.realpath(it["path"]), dst)
            except OSError:
                shutil.copyfile(it["path"], dst)
    return root


def refuse_overwriting_inputs(items, report_path):
    inputs = {canonical(it["path"]) for it in items}
    if canonical(report_path) in inputs:
        raise BatchError(f"the report {report_path} is one of the inputs: choose another --report")
    for it in items:
        for out in it["canon_outputs"]:
            if canonical(out) in inputs:
                raise BatchError(
                    f"the output {canonical(out)} would overwrite the input {it['path']}: "
                    "choose another output folder"
                )


def plan(a, inputs, manifest, outdir):
    """The items of a run with their outputs (batch's `execute` up to the report)."""
    out_canon = canonical(outdir) if os.path.isdir(outdir) else None
    items = collect(inputs, manifest, out_canon)
    if a.shard:
        i, n = a.shard
        items = [it for it in items if fnv1a(it["rel"].encode("utf-8", "surrogateescape")) % n == i]
    if not items:
        raise BatchError("no photos to process")
    nvar = a.augment if a.augment is not None else 1
    variants = list(range(nvar)) if a.augment is not None else [None]
    try:
        os.makedirs(outdir, exist_ok=True)
    except OSError as e:
        raise BatchError(f"creating output folder {outdir}: {e.strerror}")
    out_canon = canonical(outdir)
    for it in items:
        it["outputs"] = [output_path(outdir, it["rel"], v) for v in variants]
        it["canon_outputs"] = [output_path(out_canon, it["rel"], v) for v in variants]
    return items


def run_ray(a, items, mode, options, report_path):
    """Relights the items on the actor pool; returns (report rows, seconds, actors, when each
    row arrived in seconds)."""
    import ray

    t0 = time.perf_counter()
    rows = []
    arrived = []  # when each row came back, seconds after t0
    with open(report_path, "a", encoding="utf-8") as report:

        def emit(row):
            rows.append(row)
            arrived.append(time.perf_counter() - t0)
            # One write and a flush a line: an interrupted run leaves whole lines only.
            report.write(report_line(row) + "\n")
            report.flush()

        todo = []
        for it in items:
            if a.skip_existing and all(os.path.exists(o) for o in it["outputs"]):
                emit({"input": it["path"], "outputs": it["outputs"], "faces": 0,
                      "coefficients": [], "repair_share": [], "time_ms": 0.0,
                      "skipped": True, "error": None})
            else:
                todo.append({"path": it["path"], "rel": it["rel"], "outputs": it["outputs"]})
        actors = 0
        if todo:
            import ray.data

            ctx = ray.data.DataContext.get_current()
            ctx.enable_progress_bars = a.progress
            if hasattr(ctx, "print_on_execution_start"):
                ctx.print_on_execution_start = a.progress
            cpus = int(ray.cluster_resources().get("CPU", 1))
            actors = max(1, min(a.concurrency or cpus, len(todo)))
            blocks = max(1, min(math.ceil(len(todo) / a.batch_size), 100_000))
            ds = ray.data.from_items(todo, override_num_blocks=blocks)
            map_batches = functools.partial(
                ds.map_batches,
                RelightActor,
                fn_constructor_kwargs={
                    "mode": mode, "options": options, "skip_existing": a.skip_existing,
                    "force": a.force, "threads": a.threads_per_actor,
                },
                batch_size=a.batch_size,
                batch_format="pyarrow",
                # A fixed pool of `actors` actors (what `concurrency=actors` asked for before
                # Ray 2.51), each with one call running and one queued.
                compute=ray.data.ActorPoolStrategy(size=actors, max_tasks_in_flight_per_actor=2),
                num_cpus=1,
            )
            # A task whose actor died is tried twice more, not forever (Ray Data's default,
            # which a photo that crashes its actor would never leave). Ray 2.61 takes this as a
            # deprecated extra remote argument and has no named one for it yet.
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=".*ray_remote_args.*deprecated")
                try:
                    ds = map_batches(max_task_retries=2)
                except TypeError:  # a Ray without extra remote arguments
                    ds = map_batches()
            try:
                for batch in ds.iter_batches(batch_size=None, batch_format="pyarrow"):
                    for row in batch.to_pylist():
                        emit(row)
            except Exception as e:  # the run itself failed (not a photo): say so, keep the report
                first = (str(e).strip().splitlines() or [type(e).__name__])[-1]
                raise RunStopped(
                    f"the Ray run stopped after {len(rows)} of {len(items)} photos: "
                    f"{type(e).__name__}: {first[:500]}\n"
                    f"relight: the report {report_path} has the photos done; run again with "
                    "--skip-existing to go on"
                ) from e
    return rows, time.perf_counter() - t0, actors, arrived


def steady_rate(arrived, first):
    """Photos a second once every actor is up: the rows after the first `first` (every actor's
    first call, which carries its start: a process, the imports, the models), over the time
    they took."""
    if len(arrived) <= 2 * first:
        return None
    span = arrived[-1] - arrived[first - 1]
    return (len(arrived) - first) / span if span > 0 else None


def summarize(rows):
    failed = sum(1 for r in rows if r["error"] is not None)
    skipped = sum(1 for r in rows if r["skipped"])
    return len(rows) - failed - skipped, failed, skipped


def read_report_tail(path, offset):
    lines = []
    with open(path, encoding="utf-8") as f:
        f.seek(offset)
        for line in f:
            if line.strip():
                lines.append(json.loads(line))
    return lines


def check_cli_outdir(a, outdir):
    """OUTDIR.cli, where the CLI of --compare-cli writes: new, or reused with --force or
    --skip-existing (which the CLI gets too)."""
    cli_out = outdir.rstrip("/") + ".cli"
    if os.path.isdir(cli_out) and os.listdir(cli_out) and not (a.force or a.skip_existing):
        raise BatchError(f"{cli_out} exists: remove it, or pass --force or --skip-existing")
    return cli_out


def compare_with_cli(a, cli_inputs, outdir, rows, ray_s):
    """Runs relight batch with the same inputs and flags into OUTDIR.cli and compares."""
    import numpy as np
    import relight

    cli_out = check_cli_outdir(a, outdir)
    cli_report = os.path.join(cli_out, "report.jsonl")
    offset = os.path.getsize(cli_report) if os.path.exists(cli_report) else 0
    cmd = [a.compare_cli, "batch", *cli_inputs, *mode_flags(a), "-o", cli_out, "--quiet"]
    if a.num_cpus or a.concurrency:
        # As many photos at once as Ray had actors (the CLI's default is every core).
        cmd += ["--jobs", str(a.concurrency or a.num_cpus)]
    print("relight: running " + " ".join(cmd), file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    cli_s = time.perf_counter() - t0
    problems = []
    if proc.returncode not in (0, 1) or not os.path.exists(cli_report):
        problems.append(f"relight batch exited with {proc.returncode}: {proc.stderr.strip()}")
        return problems, cli_s, None
    cli_rows = read_report_tail(cli_report, offset)
    for line in cli_rows:
        if tuple(line) != REPORT_KEYS:
            problems.append(f"the CLI's report line for {line.get('input')} has keys {list(line)}")
            break

    # The files: every output the CLI wrote is in OUTDIR, byte for byte.
    counts = {"identical": 0, "pixels_equal": 0, "different": 0, "missing": 0}
    cli_files = []
    for dirpath, _, files in os.walk(cli_out):
        for f in files:
            p = os.path.join(dirpath, f)
            rel = os.path.relpath(p, cli_out)
            if rel != "report.jsonl":
                cli_files.append(rel)
    for rel in sorted(cli_files):
        mine, theirs = os.path.join(outdir, rel), os.path.join(cli_out, rel)
        if not os.path.exists(mine):
            counts["missing"] += 1
            problems.append(f"{rel}: written by the CLI, not by Ray")
            continue
        with open(mine, "rb") as f1, open(theirs, "rb") as f2:
            same = f1.read() == f2.read()
        if same:
            counts["identical"] += 1
            continue
        try:
            x, y = relight.read(mine), relight.read(theirs)
            equal = x.shape == y.shape and x.dtype == y.dtype and np.array_equal(x, y)
            detail = "" if equal else (
                f", max difference {int(np.abs(x.astype(np.int64) - y.astype(np.int64)).max())}"
                if x.shape == y.shape else f", shapes {x.shape} and {y.shape}")
        except relight.Error as e:
            equal, detail = False, f" ({e})"
        counts["pixels_equal" if equal else "different"] += 1
        problems.append(
            f"{rel}: bytes differ, decoded pixels {'equal' if equal else 'differ'}{detail}"
        )
    ray_outputs = {os.path.relpath(o, outdir) for r in rows for o in r["outputs"]}
    for rel in sorted(ray_outputs - set(cli_files)):
        problems.append(f"{rel}: written by Ray, not by the CLI")

    # The reports: the same photos, failing the same way, with the same estimates.
    mine = {r["input"]: r for r in rows}
    theirs = {r["input"]: r for r in cli_rows}
    if set(mine) != set(theirs):
        problems.append(
            f"the reports name different photos: only Ray {sorted(set(mine) - set(theirs))}, "
            f"only the CLI {sorted(set(theirs) - set(mine))}"
        )
    failed_mine = {k for k, r in mine.items() if r["error"] is not None}
    failed_theirs = {k for k, r in theirs.items() if r["error"] is not None}
    if failed_mine != failed_theirs:
        problems.append(
            f"different photos failed: Ray {sorted(failed_mine)}, CLI {sorted(failed_theirs)}"
        )
    notes = []
    for k in sorted(set(mine) & set(theirs)):
        m, t = mine[k], theirs[k]
        if m["skipped"] != t["skipped"]:
            problems.append(f"{k}: skipped {m['skipped']} (Ray) and {t['skipped']} (CLI)")
        if m["error"] is None and t["error"] is None:
            if m["faces"] != t["faces"]:
                problems.append(f"{k}: {m['faces']} faces (Ray), {t['faces']} (CLI)")
            elif not np.array_equal(np.asarray(m["coefficients"], np.float32).reshape(-1),
                                    np.asarray(t["coefficients"], np.float32).reshape(-1)):
                problems.append(f"{k}: different estimated coefficients")
        elif m["error"] != t["error"] and m["error"] is not None and t["error"] is not None:
            notes.append(f"{k}: error worded differently: Ray {m['error']!r}, CLI {t['error']!r}")
    return problems, cli_s, {"counts": counts, "cli_rows": cli_rows, "notes": notes,
                             "returncode": proc.returncode, "cli_out": cli_out}


def main(argv=None):
    a = parse_args(sys.argv[1:] if argv is None else argv)
    outdir = a.output
    inputs = list(a.inputs)
    manifest = a.manifest
    repeat_dir = None
    try:
        if a.repeat > 1:
            originals = collect(inputs, manifest, None)
            if not originals:
                raise BatchError("no photos to process")
            repeat_dir = make_repeat_folder(originals, a.repeat)
            inputs, manifest = [repeat_dir], None
            print(f"relight: {len(originals)} photos x {a.repeat} in {repeat_dir}",
                  file=sys.stderr)
        # The CLI takes --manifest only beside an INPUT; `@FILE` is the same manifest.
        cli_inputs = ([f"@{manifest}"] if manifest else []) + inputs

        if a.compare_cli:
            check_cli_outdir(a, outdir)
        items = plan(a, inputs, manifest, outdir)
        report_path = a.report or os.path.join(outdir, "report.jsonl")
        refuse_overwriting_inputs(items, report_path)

        need_ray = not (a.skip_existing and all(
            os.path.exists(o) for it in items for o in it["outputs"]))
        if need_ray:
            import ray

            if a.address:
                ray.init(address=a.address, logging_level="warning")
            else:
                ray.init(num_cpus=a.num_cpus or os.cpu_count(), include_dashboard=False,
                         logging_level="warning")
        t_mode = time.perf_counter()
        mode, default_back = resolve_mode(a)
        mode_s = time.perf_counter() - t_mode
        options = {
            "back": a.back or default_back,
            "region": a.region,
            "repair": a.repair,
            "albedo_bound": a.albedo,
        }
        rows, ray_s, actors, arrived = run_ray(a, items, mode, options, report_path)
        ray_s += mode_s  # the reference light (--from) is part of the run, as in batch
        written, failed, skipped = summarize(rows)
        sys.stdout.flush()
        print(
            f"relight: {written} of {len(rows)} photos processed ({failed} failed, "
            f"{skipped} skipped); report in {report_path}",
            file=sys.stderr,
        )
        status = EXIT_FAILED if failed else 0
        done = len(rows) - skipped
        print("\n== Ray ==")
        print(f"photos: {len(rows)}  written: {written}  failed: {failed}  skipped: {skipped}")
        if done:
            print(f"time: {ray_s:.2f} s with {actors} actors  rate: {done / ray_s:.2f} photos/s")
            steady = steady_rate(arrived, actors * a.batch_size) if not skipped else None
            if steady:
                print(f"rate once every actor is up (after each one's first call): {steady:.2f} photos/s")

        if a.compare_cli:
            problems, cli_s, info = compare_with_cli(a, cli_inputs, outdir, rows, ray_s)
            print("\n== relight batch (CLI) ==")
            if info is not None:
                c = info["counts"]
                cli_rows = info["cli_rows"]
                cli_done = sum(1 for r in cli_rows if not r["skipped"])
                cli_failed = sum(1 for r in cli_rows if r["error"] is not None)
                print(f"photos: {len(cli_rows)}  failed: {cli_failed}  exit code: "
                      f"{info['returncode']}  output: {info['cli_out']}")
                if cli_done and done:
                    print(f"time: {cli_s:.2f} s  rate: {cli_done / cli_s:.2f} photos/s")
                    print(f"\nratio Ray/CLI (rate): {(done / ray_s) / (cli_done / cli_s):.2f}")
                print(f"files the CLI wrote: {sum(c.values())}: identical {c['identical']}, "
                      f"bytes differ but pixels equal {c['pixels_equal']}, "
                      f"different {c['different']}, missing in Ray's output {c['missing']}")
                for n in info["notes"]:
                    print(f"note: {n}")
            for p in problems:
                print(f"MISMATCH: {p}")
            if problems:
                print("\nRESULT: MISMATCH between Ray and the CLI")
                status = EXIT_MISMATCH
            else:
                print("\nRESULT: MATCH: every output the CLI wrote is byte-identical in "
                      f"{outdir}, and the same photos failed")
        return status
    except BatchError as e:
        print(f"relight: {e}", file=sys.stderr)
        return EXIT_USAGE
    except RunStopped as e:
        print(f"relight: {e}", file=sys.stderr)
        return EXIT_STOPPED
    finally:
        if repeat_dir:
            shutil.rmtree(repeat_dir, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
