"""Command line: ``pyraster render [MESH] -o out.png``, ``pyraster batch SPEC -o OUTDIR`` (many views,
on Dask workers: ``pyraster.batch``), ``pyraster info`` and ``pyraster cache [info|clear|prune]``
(also ``python -m pyraster``).

Exit codes, for scripts: 0 success; 1 an unexpected error (a bug: the traceback is printed);
2 a bad command line (argparse's convention); 3 the mesh file is missing, unreadable, or cannot
be drawn as asked (no texture coordinates for ``--shader textured``); 4 the output cannot be
written (missing folder, unsupported format, no video plugin for .mp4); 130 interrupted (Ctrl-C).
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
from pathlib import Path
from typing import Iterable, Optional, Sequence

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_INPUT = 3
EXIT_OUTPUT = 4

# Still-image formats imageio writes through Pillow; those without alpha get RGB.
IMAGE_FORMATS = {".png": True, ".tif": True, ".tiff": True, ".webp": True, ".bmp": False,
                 ".jpg": False, ".jpeg": False}
VIDEO_FORMATS = (".gif", ".mp4")
DEFAULT_SAMPLES = 4  # MSAA 4x, as viewers anti-alias; --samples 1 for exact single-sample pixels


class _OutputError(Exception):
    """The output file cannot be written (exit code 4)."""


class _MeshError(Exception):
    """The mesh is missing, unreadable, or not drawable with the shader (exit code 3)."""


class _CameraError(Exception):
    """The camera options describe no view of this mesh (exit code 2, a usage error)."""


def _numbers(text: str, counts: Sequence[int], what: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(x) for x in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) not in counts or not all(abs(v) < float("inf") for v in vals):
        want = " or ".join(str(c) for c in counts)
        raise argparse.ArgumentTypeError(f"{what} must be {want} comma-separated numbers, got {text!r}")
    return vals


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 800x600, got {text!r}") from None
    if not (1 <= w <= 32768 and 1 <= h <= 32768):
        raise argparse.ArgumentTypeError(f"size must be between 1x1 and 32768x32768, got {text!r}")
    return w, h


def _camera_arg(text: str):
    """AZ,EL[,DIST] numbers, or ``scene`` / ``scene:NAME`` for a camera of the file."""
    if text == "scene" or text.startswith("scene:"):
        from pyraster.view import SceneCamera

        name = text[len("scene:"):] if ":" in text else None
        if name == "":
            raise argparse.ArgumentTypeError("--camera scene:NAME needs a camera name after the colon")
        return SceneCamera(name)
    return _numbers(text, (2, 3), "--camera (AZIMUTH,ELEVATION[,DISTANCE], scene or scene:NAME)")


def _save_arg(text: str) -> tuple[str, ...]:
    from pyraster import BUILTIN_OUTPUTS

    names = tuple(n.strip() for n in text.split(","))
    bad = [n for n in names if n not in BUILTIN_OUTPUTS]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"--save takes built-in outputs from "
                                         f"{', '.join(sorted(BUILTIN_OUTPUTS))}; "
                                         f"got {', '.join(repr(n) for n in bad) or repr(text)}")
    return tuple(dict.fromkeys(names))


def _vec3(text: str) -> tuple[float, ...]:
    return _numbers(text, (3,), "a point")


def _light_arg(text: str):
    from pyraster import lighting

    vals = _numbers(text, (3, 6), "--light (X,Y,Z[,R,G,B])")
    if not any(vals[:3]):
        raise argparse.ArgumentTypeError(f"--light direction must not be zero, got {text!r}")
    return lighting.directional(vals[:3], vals[3:] if len(vals) == 6 else (1.0, 1.0, 1.0))


def _color_arg(text: str) -> tuple[float, ...]:
    vals = _numbers(text, (3, 4), "--background (R,G,B[,A] in 0..1)")
    return vals if len(vals) == 4 else vals + (1.0,)


class Progress:
    """A progress bar on stderr: tqdm's when it is installed, else a one-line one of our own
    (redrawn in place on a terminal; a single summary line otherwise, so logs stay short)."""

    def __init__(self, total: int, desc: str, enabled: bool = True) -> None:
        self.total, self.desc, self.n, self.t0 = total, desc, 0, time.perf_counter()
        self.enabled = enabled
        self._tqdm = None
        if enabled and importlib.util.find_spec("tqdm") is not None:
            from tqdm import tqdm

            self._tqdm = tqdm(total=total, desc=desc, unit="frame", file=sys.stderr)
        self._tty = sys.stderr.isatty()

    def update(self) -> None:
        self.n += 1
        if not self.enabled:
            return
        if self._tqdm is not None:
            self._tqdm.update(1)
        elif self._tty:
            done = int(30 * self.n / self.total)
            rate = (time.perf_counter() - self.t0) / self.n
            sys.stderr.write(f"\r{self.desc} [{'#' * done}{'.' * (30 - done)}] {self.n}/{self.total} "
                             f"frames, {rate:.2f} s/frame")
            sys.stderr.flush()

    def close(self) -> None:
        if not self.enabled:
            return
        if self._tqdm is not None:
            self._tqdm.close()
            return
        dt = time.perf_counter() - self.t0
        sys.stderr.write(("\n" if self._tty else "") +
                         f"{self.desc}: {self.n}/{self.total} frames in {dt:.1f} s\n")


def _check_output(path: Path, turntable: int) -> str:
    ext = path.suffix.lower()
    if not path.parent.is_dir():
        raise _OutputError(f"{path}: the folder {path.parent} does not exist")
    if turntable:
        if ext not in VIDEO_FORMATS:
            raise _OutputError(f"{path}: --turntable writes an animation: use a .gif or .mp4 file")
        if ext == ".mp4" and not any(importlib.util.find_spec(m) for m in ("imageio_ffmpeg", "av")):
            raise _OutputError(f"{path}: writing .mp4 needs imageio's ffmpeg or pyav plugin "
                               "(pip install imageio-ffmpeg); .gif works without one")
    elif ext not in IMAGE_FORMATS:
        raise _OutputError(f"{path}: unsupported image format {ext or '(none)'}; use one of "
                           f"{', '.join(IMAGE_FORMATS)}")
    return ext


def _write(path: Path, frames: list, fps: float) -> None:
    import numpy as np

    from pyraster import images

    ext = path.suffix.lower()
    try:
        if ext == ".png":  # Pillow's own bytes, without imageio's plugin search (0.1 s)
            images.save_image(path, frames[0])
            return
        import imageio.v3 as iio

        if ext in VIDEO_FORMATS:
            rgb = np.stack([f[..., :3] for f in frames])
            if ext == ".gif":
                # Pillow's GIF writer: duration per frame in ms, loop forever.
                iio.imwrite(path, rgb, extension=".gif", duration=1000.0 / fps, loop=0)
            else:
                iio.imwrite(path, rgb, extension=".mp4", fps=fps)
        else:
            img = frames[0] if IMAGE_FORMATS[ext] else frames[0][..., :3]
            iio.imwrite(path, img, extension=ext)
    except OSError as e:
        raise _OutputError(f"{path}: cannot write it ({e.strerror or e})") from None


def render(mesh: Optional[str], out: str, size: tuple[int, int], cull: str = "back", *,
           shader: str = "phong", camera=None, eye: Optional[tuple] = None,
           target: Optional[tuple] = None, fov: float = 40.0, lights: Optional[list] = None,
           background: Optional[tuple] = None, turntable: int = 0, fps: float = 25.0,
           progress: bool = True, samples: int = DEFAULT_SAMPLES, ssaa: int = 1,
           texture: Optional[str] = None, save: Sequence[str] = (), line_width: float = 1.0,
           environment: Optional[str] = None) -> str:
    """Render ``mesh`` (or the built-in scene) to ``out``; returns a one-line summary.

    ``camera`` is (azimuth, elevation[, distance]), a ``view.SceneCamera`` (one of the file's
    cameras) or None (frame the whole scene). ``samples`` (1 or 4, MSAA) and ``ssaa`` (supersampling
    per axis) anti-alias; ``texture`` is an image for the parts that have texture coordinates and
    no texture; ``save`` names built-in outputs written beside ``out`` (``save_outputs``);
    ``line_width`` is the wireframe set's, in pixels; ``environment`` ("studio" or an
    equirectangular image) lights the pbr set (``pyraster.environment``).

    Raises ``_MeshError`` for the mesh or the texture (exit code 3), ``_CameraError`` for a camera
    that gives no view (exit code 2) and ``_OutputError`` for the output (exit code 4); see
    ``pyraster.view.Renderer`` for the shading.
    """
    import warnings

    import numpy as np

    from pyraster import Framebuffer, view

    path = Path(out)
    _check_output(path, turntable)
    opts = {} if background is None else {"background": background}
    if shader == "wireframe":
        opts["uniforms"] = {"line_width": line_width}
    try:
        renderer = view.Renderer(mesh, shader, lights=lights, cull=cull, texture=texture,
                                 environment=environment, **opts)
    except (OSError, ValueError) as e:
        raise _MeshError(str(e)) from None
    w, h = size
    # The first view's matrices now, so that a bad camera is a usage error and not a failed draw
    # (a turntable orbits about the vertical: its other views are as good as the first).
    try:
        cam = _camera(camera, eye, target, fov)
        renderer.camera_matrices(cam, w / h)
        # pbr shades in linear colour: an sRGB framebuffer encodes it for display (as view.Renderer's)
        fb = Framebuffer(w, h, attachments=tuple(save), samples=samples, supersample=ssaa,
                         srgb=shader == "pbr")
    except ValueError as e:
        raise _CameraError(str(e)) from None
    outputs = ("color",) + tuple(save) if save else None
    frames, extra, times, compiled, warned = [], {n: [] for n in save}, [], False, set()
    bar = Progress(turntable, "turntable", progress) if turntable else None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for i in range(max(turntable, 1)):
            view_i = cam.orbited(360.0 * i / turntable) if turntable else cam
            renderer.render(view_i, framebuffer=fb, outputs=outputs)
            frames.append(fb.image().copy())
            for n in save:
                extra[n].append(np.array(fb[n]))  # the values as rendered, not an image of them
            times.append(renderer.last_seconds)
            compiled |= renderer.last_compiled
            if bar is not None:
                bar.update()
            for wmsg in caught:
                if str(wmsg.message) not in warned:  # once, not once a frame
                    warned.add(str(wmsg.message))
                    print(f"pyraster: warning: {wmsg.message}", file=sys.stderr)
            caught.clear()
    if bar is not None:
        bar.close()
    _write(path, frames, fps)
    saved = save_outputs(path, extra, fps)
    also = f"; also {', '.join(saved)}" if saved else ""
    if not turntable:
        return f"wrote {out}: {w}x{h}, {renderer.summary()}{also}"
    # The first frame loads (or compiles) the program: reported apart from the steady frame time.
    steady = sorted(times[1:])[len(times[1:]) // 2] if len(times) > 1 else times[0]
    return (f"wrote {out}: {turntable} frames {w}x{h}, {steady * 1000:.1f} ms/frame (median), "
            f"first frame {times[0]:.2f} s ({'compiling' if compiled else 'loading'} the program){also}")


def _camera(camera, eye, target, fov):
    """The view the options ask for: a file's camera, an orbit or fixed ``view.Camera``, or, when
    nothing is given, the default orbit camera that frames the whole scene."""
    from pyraster import view

    if isinstance(camera, view.SceneCamera):
        return camera
    kw = {"fov": fov, "target": target, "eye": eye}
    if camera is not None:
        kw.update(azimuth=camera[0], elevation=camera[1], distance=camera[2] if len(camera) > 2 else None)
    return view.Camera(**kw)


def save_outputs(path: Path, outputs: dict, fps: float) -> list[str]:
    """Write each built-in output beside ``path``: ``STEM.NAME.npy`` (the values as rendered: (H, W[,
    C]), or (frames, H, W[, C]) for a turntable) and ``STEM.NAME`` + the image's suffix, visualised
    (``pyraster.visualize``: ids in colours, depth as grey, vectors as RGB). Returns the file names."""
    import numpy as np

    from pyraster import visualize

    written = []
    for name, frames in outputs.items():
        npy = path.with_name(f"{path.stem}.{name}.npy")
        pic = path.with_name(f"{path.stem}.{name}{path.suffix}")
        try:
            np.save(npy, frames[0] if len(frames) == 1 else np.stack(frames))
        except OSError as e:
            raise _OutputError(f"{npy}: cannot write it ({e.strerror or e})") from None
        _write(pic, [visualize(f) for f in frames], fps)
        written += [npy.name, pic.name]
    return written


def info() -> str:
    """Versions, threads, CPU target and the kernel cache: what a bug report needs."""
    import platform

    import numba

    import pyraster

    def version(mod: str) -> str:
        if importlib.util.find_spec(mod) is None:
            return "not installed"
        try:
            return getattr(__import__(mod), "__version__", "installed")
        except Exception as e:  # noqa: BLE001 - a broken optional package is reported, not fatal
            return f"broken ({type(e).__name__})"

    lines = [
        f"pyraster {pyraster.__version__} ({Path(pyraster.__file__).parent})",
        f"python {platform.python_version()} ({sys.executable})",
        f"platform {platform.platform()}",
    ]
    for mod in ("numpy", "numba", "llvmlite", "trimesh", "imageio", "PIL"):
        lines.append(f"{'pillow' if mod == 'PIL' else mod} {version(mod)}")
    optional = {"tqdm": "progress bars", "ipywidgets": "orbit view in Jupyter",
                "imageio_ffmpeg": ".mp4 output", "moderngl": "llvmpipe comparisons",
                "distributed": "pyraster batch on Dask workers"}
    for mod, why in optional.items():
        lines.append(f"{mod} {version(mod)} (optional: {why})")
    lines += [
        f"threads {numba.get_num_threads()} (NUMBA_NUM_THREADS={numba.config.NUMBA_NUM_THREADS}, "
        f"{os.cpu_count()} CPUs)",
        f"cpu target {numba.config.CPU_NAME or 'host'}",
        cache_info() + "; set PYRASTER_CACHE_DIR to move it",
    ]
    return "\n".join(lines)


def cache_info() -> str:
    """One line: the cache folder, its compiled modules (stale ones apart) and their size."""
    from pyraster import cache

    st = cache.stats()
    stale = f", {st.stale} stale (pyraster cache prune)" if st.stale else ""
    return f"cache {st.folder}: {st.modules} compiled modules{stale}, {_bytes_text(st.bytes)}"


def _bytes_text(n: int) -> str:
    return f"{n / 2**20:.1f} MiB" if n >= 2**20 else f"{n / 2**10:.0f} KiB"


def cache_command(action: str) -> str:
    """``pyraster cache [info|clear|prune]``: what it did, one line."""
    from pyraster import cache

    if action == "clear":
        return f"removed {_bytes_text(cache.clear())} of compiled variants from {cache.cache_dir()}"
    if action == "prune":
        return f"removed {_bytes_text(cache.prune())} of stale variants from {cache.cache_dir()}"
    return cache_info()


def _parser() -> argparse.ArgumentParser:
    from pyraster.view import SHADERS

    codes = __doc__.split("\n\n", 1)[1].replace("``", "")
    parser = argparse.ArgumentParser(prog="pyraster", epilog=codes,
                                     description="pyraster: render meshes and scenes with Python shaders "
                                                 "compiled by Numba.",
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a mesh (default: a built-in scene) to an image or animation",
                       description="Render MESH (any file trimesh reads; a scene file keeps its nodes, "
                                   "materials and camera) or, without one, a built-in scene.",
                       epilog=codes, formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("mesh", nargs="?", help="OBJ, PLY, STL, OFF, GLB/glTF, ... (default: a built-in sphere)")
    r.add_argument("-o", "--output", default="pyraster.png",
                   help="image (.png, .jpg, ...) or, with --turntable, .gif/.mp4 (default pyraster.png)")
    r.add_argument("--shader", choices=SHADERS,
                   help="shading set (default: pbr for glTF files, else phong; view.default_shader)")
    r.add_argument("--wireframe", action="store_true",
                   help="draw the triangles' edges over the Phong-lit surface (--shader wireframe)")
    r.add_argument("--line-width", type=float, default=1.0, metavar="PX",
                   help="wireframe line width in pixels (default 1)")
    r.add_argument("--size", type=_size, default=(800, 600), metavar="WxH", help="default 800x600")
    r.add_argument("--camera", type=_camera_arg, metavar="AZ,EL[,DIST]|scene[:NAME]",
                   help="orbit camera: azimuth and elevation in degrees, distance from the target "
                        "(default 20,15 and a distance that frames the whole scene); write "
                        "--camera=-30,10 when the first number is negative. 'scene' uses the file's "
                        "first camera, 'scene:NAME' the one named NAME")
    r.add_argument("--eye", type=_vec3, metavar="X,Y,Z", help="explicit camera position (overrides --camera)")
    r.add_argument("--target", type=_vec3, metavar="X,Y,Z",
                   help="point looked at (default: the mesh's centre)")
    r.add_argument("--fov", type=float, default=40.0, help="vertical field of view in degrees (default 40)")
    r.add_argument("--light", type=_light_arg, action="append", metavar="X,Y,Z[,R,G,B]",
                   help="a directional light towards X,Y,Z in camera space (x right, y up, z towards "
                        "you); repeat for up to 4 (default: a key and a fill light)")
    r.add_argument("--background", type=_color_arg, metavar="R,G,B[,A]", help="clear colour, 0..1")
    r.add_argument("--cull", choices=("none", "back", "front"), default="back",
                   help="default back (a glTF double-sided material is never culled)")
    r.add_argument("--samples", type=int, choices=(1, 4), default=DEFAULT_SAMPLES,
                   help=f"MSAA samples per pixel (default {DEFAULT_SAMPLES}); 1 for exact single-sample "
                        "pixels")
    r.add_argument("--ssaa", type=int, default=1, metavar="N",
                   help="supersample N x N per pixel (1 to 16; default 1), on top of --samples")
    r.add_argument("--texture", metavar="IMAGE",
                   help="an image (PNG, JPEG, ...) as the texture of a mesh that has texture coordinates "
                        "and no texture of its own")
    r.add_argument("--environment", metavar="studio|IMAGE",
                   help="image-based light for the pbr set: 'studio' (built in) or an equirectangular "
                        "image (row 0 the zenith); smooth metals mirror it (default: none)")
    r.add_argument("--save", type=_save_arg, default=(), metavar="NAME[,NAME]",
                   help="also write built-in outputs beside the image: OUT.NAME.npy (as rendered) and "
                        "OUT.NAME.png (or the animation's format), e.g. depth_linear,triangle_id,normal")
    r.add_argument("--turntable", type=int, default=0, metavar="N",
                   help="render N frames around the model into a .gif (or .mp4)")
    r.add_argument("--fps", type=float, default=25.0, help="turntable frames per second (default 25)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")
    sub.add_parser("info", help="versions, threads, CPU target, cache location and size")
    c = sub.add_parser("cache", help="the compiled-kernel cache: its size, clear it, prune stale variants",
                       description="The folder of compiled program variants ($PYRASTER_CACHE_DIR, default "
                                   "~/.cache/pyraster). Without an action: its size.")
    c.add_argument("action", nargs="?", choices=("info", "clear", "prune"), default="info",
                   help="info (default): size and variants; clear: remove every compiled variant; prune: "
                        "remove the variants of other pyraster/Numba/NumPy/Python versions (never loaded "
                        "again) and temporary files left by killed processes")
    _batch_parser(sub)
    return parser


def _batch_parser(sub) -> None:
    from pyraster import batch

    b = sub.add_parser("batch", help="render many views of many meshes (on Dask workers) into a folder",
                       description="Render every mesh of SPEC from every camera of SPEC into OUTDIR, "
                                   "with OUTDIR/manifest.jsonl (one JSON line per view); a rerun skips "
                                   "the views already done.",
                       epilog=batch.EXIT_CODES)
    b.add_argument("spec", help="JSON or TOML file: meshes (globs allowed), cameras, shading, outputs, size")
    b.add_argument("-o", "--output", required=True, metavar="OUTDIR",
                   help="folder of the outputs and the manifest")
    b.add_argument("--workers", type=int, metavar="N",
                   help="worker processes on this machine (default one per core); 0 renders in this "
                        "process without Dask")
    b.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing Dask scheduler (tcp://host:8786) instead of a local cluster")
    b.add_argument("--no-resume", action="store_true", help="render every view again")
    b.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")


def main(argv: Optional[Iterable[str]] = None) -> int:
    parser = _parser()
    args = parser.parse_args(None if argv is None else list(argv))
    if args.command == "info":
        print(info())
        return EXIT_OK
    if args.command == "cache":
        print(cache_command(args.action))
        return EXIT_OK
    if args.command == "batch":
        from pyraster import batch

        if args.workers is not None and args.workers < 0:
            parser.error(f"--workers must be 0 or more, got {args.workers}")
        if args.workers is not None and args.scheduler:
            parser.error("--workers starts a local cluster, --scheduler uses an existing one: give one")
        return batch.main(args.spec, args.output, workers=args.workers, scheduler=args.scheduler,
                          resume=not args.no_resume, quiet=args.quiet)
    if args.turntable < 0 or (args.turntable and args.turntable > 3600):
        parser.error(f"--turntable must be between 1 and 3600 frames, got {args.turntable}")
    if not 0 < args.fov < 180:
        parser.error(f"--fov must be in (0, 180) degrees, got {args.fov}")
    if not 0 < args.fps <= 1000:
        parser.error(f"--fps must be in (0, 1000], got {args.fps}")
    orbit = isinstance(args.camera, tuple)
    if orbit and not -90 < args.camera[1] < 90:
        parser.error(f"--camera elevation must be in (-90, 90) degrees, got {args.camera[1]:g}")
    if orbit and len(args.camera) == 3 and not args.camera[2] > 0:
        parser.error(f"--camera distance must be positive, got {args.camera[2]:g}")
    if not 1 <= args.ssaa <= 16:
        parser.error(f"--ssaa must be between 1 and 16, got {args.ssaa}")
    if args.eye is not None and args.target is not None and args.eye == args.target:
        parser.error("--eye and --target must differ")
    if args.wireframe and args.shader not in (None, "wireframe"):
        parser.error("--wireframe draws the wireframe set; it cannot be combined with "
                     f"--shader {args.shader}")
    shader = "wireframe" if args.wireframe else args.shader  # None: view.default_shader, below
    if not 0 < args.line_width <= 64:  # NaN fails too
        parser.error(f"--line-width must be in (0, 64] pixels, got {args.line_width}")
    from pyraster import lighting

    if args.light and len(args.light) > lighting.MAX_LIGHTS:
        parser.error(f"at most {lighting.MAX_LIGHTS} --light options, got {len(args.light)}")
    try:
        from pyraster.view import default_shader

        shader = shader or default_shader(args.mesh)
        if args.environment is not None and shader != "pbr":
            parser.error(f"--environment lights the pbr set only; the shader here is {shader!r} "
                         "(add --shader pbr)")
        summary = render(args.mesh, args.output, args.size, args.cull, shader=shader,
                         camera=args.camera, eye=args.eye, target=args.target, fov=args.fov,
                         lights=args.light, background=args.background, turntable=args.turntable,
                         fps=args.fps, progress=not args.quiet, samples=args.samples, ssaa=args.ssaa,
                         texture=args.texture, save=args.save, line_width=args.line_width,
                         environment=args.environment)
    except _OutputError as e:
        print(f"pyraster: error: {e}", file=sys.stderr)
        return EXIT_OUTPUT
    except _MeshError as e:
        print(f"pyraster: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    except _CameraError as e:
        parser.error(f"camera: {e}")
    except KeyboardInterrupt:
        print("pyraster: interrupted", file=sys.stderr)
        return 130  # the shell's code for SIGINT
    if not args.quiet:
        print(summary)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
