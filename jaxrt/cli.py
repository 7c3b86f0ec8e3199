"""Command line: ``jaxrt render SCENE [--spp N] [--seed S] [--out FILE] ...``,
``jaxrt experiment CONFIG [KEY=VALUE ...]`` and ``jaxrt fit CONFIG [KEY=VALUE ...]``.

Compiled programs are kept on disk between runs (:mod:`jaxrt.xla.compile_cache`;
``JAXRT_CACHE_DIR`` picks the folder, empty turns it off).

Bad input (a malformed scene, a missing mesh, a bad option) prints one line naming
the file, the key and what was expected, and exits with status 2, no traceback.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
from pathlib import Path

from jaxrt.xla.compile_cache import enable_compile_cache  # imports JAX only when called


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    from jaxrt.limits import MAX_INT32

    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    if value > MAX_INT32:
        raise argparse.ArgumentTypeError(f"expected a positive integer up to {MAX_INT32}, got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {value}")
    return value


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _seed(text: str) -> int:
    from jaxrt.limits import MAX_SEED

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"expected an integer in [0, {MAX_SEED}], got {value}")
    return value


def _assignment(text: str) -> tuple[str, object]:
    import yaml

    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE (e.g. camera.fov=30), got {text!r}")
    key, value = text.split("=", 1)
    try:
        return key.strip(), yaml.safe_load(value)
    except yaml.YAMLError as e:
        detail = " ".join(str(e).split())  # one line: YAML's message spans several
        raise argparse.ArgumentTypeError(f"cannot parse the value of {key!r}: {detail}") from None


class _Parser(argparse.ArgumentParser):
    """Usage errors in one line: the usage argparse prints first would hide the line
    that matters (subcommands' parsers are of this class too)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="jaxrt",
        description="A JAX research renderer.",
        epilog="Compiled programs are cached in ~/.cache/jaxrt/xla (JAXRT_CACHE_DIR=DIR picks another "
        "folder, JAXRT_CACHE_DIR= turns the cache off), so a scene compiles once, not in every run.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a scene to an image", description="Render a YAML scene.")
    r.add_argument("scene", help="scene file (YAML, see docs/scene-format.md)")
    r.add_argument("--spp", type=_positive_int, help="samples per pixel (default: the scene's film.spp)")
    r.add_argument("--seed", type=_seed, default=0, help="random seed (default 0)")
    r.add_argument("--out", help="output image, .exr (linear float) or .png (sRGB); default SCENE_NAME.exr")
    r.add_argument("--width", type=_positive_int, help="film width in pixels")
    r.add_argument("--height", type=_positive_int, help="film height in pixels")
    r.add_argument("--exposure", type=_finite_float, default=0.0, help="PNG exposure in stops (default 0)")
    r.add_argument(
        "--transfer", choices=("srgb", "gamma", "linear"), default="srgb",
        help="PNG encoding: the sRGB curve (default), a pure power 1/GAMMA, or none",
    )
    r.add_argument("--gamma", type=_positive_float, default=2.2, help="exponent for --transfer gamma (default 2.2)")
    r.add_argument(
        "--set", dest="overrides", action="append", type=_assignment, default=[], metavar="KEY=VALUE",
        help="override any scene key (KEY=null removes it), e.g. --set camera.fov=30 --set integrator.type=normals",
    )
    r.add_argument("--quiet", action="store_true", help="no progress bar (the final one-line 'wrote ...' summary is still printed, on stderr)")
    e = sub.add_parser(
        "experiment", help="run an estimator experiment",
        description="Render a scene under several strategies and budgets and measure error, "
        "variance, time and efficiency (config format: configs/README.md).",
    )
    e.add_argument("config", help="experiment config (YAML)")
    e.add_argument(
        "overrides", nargs="*", metavar="KEY=VALUE",
        help="override a config key (spp=1,2,4; film.width=64) or a strategy key for every "
        "strategy (rr_p=0.3) or one (strategies[1].mis=nee); a comma list on a strategy key sweeps it",
    )
    e.add_argument("--out", help="results folder (default results/NAME-TIMESTAMP); an existing one resumes")
    e.add_argument("--quiet", action="store_true", help="no per-render log lines")
    f = sub.add_parser(
        "fit", help="fit scene parameters to a target image",
        description="Fit named scene parameters (light positions, intensities, radiances, angles, "
        "reflectances) to a target image with an optimistix solver (config format: docs/fitting.md).",
    )
    f.add_argument("config", help="fit config (YAML)")
    f.add_argument(
        "overrides", nargs="*", metavar="KEY=VALUE",
        help="override a config key (solver=dogleg, spp=8) or a parameter's start or bounds "
        "(parameters.emitters[0].intensity.init=[1,1,1])",
    )
    f.add_argument("--out", help="results folder (default results/fit-NAME-TIMESTAMP)")
    f.add_argument("--quiet", action="store_true", help="no progress bar (the fitted values are still printed on stdout, and the one-line 'wrote ...' summary on stderr)")
    return parser


def _check_writable(out: Path) -> None:
    """Refuse an output the render could not be written to, before rendering."""
    import tempfile

    from jaxrt.errors import JaxrtInputError

    if out.is_dir():
        raise JaxrtInputError(f"{out} is a folder; give an image file name", key="--out")
    folder = out.parent
    if not folder.is_dir():
        raise JaxrtInputError(f"the folder {folder} does not exist", key="--out")
    try:  # a probe file: permissions alone do not say (root, read-only mounts, /proc)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".jaxrt-probe-"):
            pass
    except OSError as e:
        raise JaxrtInputError(f"cannot write to {folder}: {e.strerror or e}", key="--out") from None


def _render(args, stop: _StopAfterPass) -> int:
    import jaxrt
    from jaxrt.errors import JaxrtInputError

    out = Path(args.out) if args.out else Path(Path(args.scene).stem + ".exr")
    _check_writable(out)  # a folder first: its name has no extension to complain about
    if out.suffix.lower() not in (".exr", ".png"):
        raise JaxrtInputError(
            f"unsupported output format {out.suffix!r} for {out}; use .exr or .png", key="--out"
        )
    from jaxrt.xla.program_cache import read_source

    read_source()  # before loading: the filed program's key is the code as it was here
    scene = jaxrt.load_scene(
        args.scene, spp=args.spp, width=args.width, height=args.height, overrides=dict(args.overrides)
    )
    if stop.stopped:
        raise KeyboardInterrupt
    result = jaxrt.render(
        scene, seed=args.seed, progress=not args.quiet, on_pass=stop.check, program_cache=True
    )
    try:
        jaxrt.save_image(
            out, result, scene_file=args.scene, exposure=args.exposure, transfer=args.transfer, gamma=args.gamma
        )
    except OSError as e:
        raise JaxrtInputError(f"cannot write the image: {e.strerror or e}", file=str(out)) from None
    spec = scene.spec
    note = " (interrupted)" if result.interrupted else ""
    print(
        f"wrote {out}: {spec.width}x{spec.height}, {result.spp} spp{note}, "
        f"render {result.render_seconds:.2f} s, compile {result.compile_seconds:.2f} s, "
        f"{result.rays_traced / max(result.render_seconds, 1e-9) / 1e6:.2f} Mrays/s",
        file=sys.stderr,
    )
    return 130 if result.interrupted else 0


def _experiment(args) -> int:
    from jaxrt.experiment import run_experiment

    log = None if args.quiet else (lambda msg: print(msg, file=sys.stderr))
    try:
        out = run_experiment(args.config, args.overrides, args.out, log=log, program_cache=True)
    except KeyboardInterrupt:
        print("jaxrt: interrupted; finished renders are kept, run again with --out to resume", file=sys.stderr)
        return 130
    print(out)
    return 0


def _fit(args) -> int:
    import numpy as np

    import jaxrt

    try:
        result = jaxrt.fit(args.config, args.overrides, args.out, progress=not args.quiet, program_cache=True)
    except KeyboardInterrupt:
        # Outside the solver's steps (loading, or writing the images): fit.json has
        # every step that finished.
        print("jaxrt: interrupted", file=sys.stderr)
        return 130
    for name, value in result.best_parameters.items():
        print(f"{name} = {np.round(np.asarray(value), 6).tolist()}")
    state = "interrupted" if result.interrupted else ("converged" if result.converged else "stopped at max_steps")
    print(
        f"wrote {result.out}: {state} after {result.steps} steps, loss {result.best_loss:.4g}, "
        f"{result.seconds:.1f} s ({result.first_step_seconds:.1f} s to the end of the first step, "
        "tracing and compiling)",
        file=sys.stderr,
    )
    return 130 if result.interrupted else 0


def main(argv: list[str] | None = None) -> int:
    from jaxrt.errors import JaxrtInputError

    args = _parser().parse_args(argv)
    try:
        # Signal handlers first: JAX is imported after them (a signal during its
        # import then stops the command cleanly, as one during the render does).
        if args.command == "render":
            with _StopAfterPass(exiting=argv is None) as stop:
                enable_compile_cache()
                return _render(args, stop)
        # The other commands take SIGTERM as Ctrl-C, which they catch.
        previous = None
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGTERM, _raise_interrupt)
        try:
            enable_compile_cache()
            if args.command == "experiment":
                return _experiment(args)
            if args.command == "fit":
                return _fit(args)
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)
    except JaxrtInputError as e:
        print(f"jaxrt: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        # A render raises it here only when stopped before its first pass (loading).
        print("jaxrt: interrupted before any samples were taken; nothing was written", file=sys.stderr)
        return 130
    return 1


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


class _StopAfterPass:
    """Ctrl-C and SIGTERM during a render set a flag instead of raising: an exception
    raised inside JAX's compiler or a garbage-collection callback is lost or leaves a
    traceback.  The render checks the flag after each pass (it stops there and the
    image is written), and further signals only set it again, so writing finishes."""

    def __init__(self, exiting: bool = False):
        self.stopped = False
        self.exiting = exiting  # the process exits after the render (the console script)
        self.saved = []

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self.saved.append((sig, signal.signal(sig, self._set)))
        return self

    def _set(self, signum, frame):
        self.stopped = True

    def check(self, _done: int) -> None:
        if self.stopped:
            raise KeyboardInterrupt  # caught by the render loop, which keeps the passes done

    def __exit__(self, *exc):
        for sig, handler in self.saved:
            # A process that is stopping ignores later signals: the handler put back
            # (Python's finalisation puts back the default too) would kill it with
            # the image written, exit -2 instead of 130.
            signal.signal(sig, signal.SIG_IGN if self.stopped and self.exiting else handler)
        return False


if __name__ == "__main__":
    sys.exit(main())
