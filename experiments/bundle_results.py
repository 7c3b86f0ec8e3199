"""Run the bundled experiments and keep their small outputs in the repository.

    python experiments/bundle_results.py [NAME ...]

Each run renders `configs/<config>.yaml` (with the overrides listed in RUNS) into
`experiments/out/runs/<NAME>/` (the full results folder: images, EXRs, PDFs) and
copies what a reader needs into `experiments/results/runs/<NAME>/`: `summary.md`,
`summary.csv`, `paired.csv`, the PNG figures (in 256 colours), and `provenance.md` (the commit, whether
the tree had uncommitted changes, the date, the machine, and the command that
regenerates the run).  Without names every run below is made, one after the other
(about 15 minutes on a 2-core laptop CPU).  A run resumes what its folder under
`experiments/out/runs/` already holds; delete that folder to measure afresh.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "out" / "runs"
KEPT = ROOT / "experiments" / "results" / "runs"

#: name -> (config, overrides)
RUNS = {
    "mis-veach": ("mis-veach", []),
    "mis-sample-counts": ("mis-sample-counts", []),
    "mis-optimal": ("mis-optimal", []),
    "rr-survival": ("rr-survival", []),
    "env-sampling": ("env-sampling", []),
    "env-compensation": ("env-compensation", []),
    "env-compensation-mitsuba": ("env-compensation", ["scene=../scenes/mitsuba/envmap-sun.xml"]),
    "convergence": ("convergence", []),
}
SMALL = ("summary.md", "summary.csv", "paired.csv", "config.yaml")


def _git(*args: str) -> str:
    done = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)
    return done.stdout.strip() if done.returncode == 0 else ""


def _small_png(src: Path, dst: Path) -> None:
    """A 256-colour copy: the noisy variance maps are 0.5-0.8 MB in full colour and a
    fifth of that in a palette, which a figure's few colour scales fit."""
    from PIL import Image

    with Image.open(src) as image:
        image.convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT).save(dst, optimize=True)


def bundle(name: str) -> Path:
    from jaxrt.experiment import run_experiment

    config, overrides = RUNS[name]
    out = run_experiment(ROOT / "configs" / f"{config}.yaml", overrides, OUT / name, log=print, program_cache=True)
    kept = KEPT / name
    if kept.exists():
        shutil.rmtree(kept)
    kept.mkdir(parents=True)
    for f in SMALL:
        if (out / f).is_file():
            shutil.copy2(out / f, kept / f)
    for png in sorted(out.glob("*.png")):
        _small_png(png, kept / png.name)
    meta = json.loads((out / "meta.json").read_text())
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no"))
    command = " ".join(["jaxrt experiment", f"configs/{config}.yaml", *overrides])
    (kept / "provenance.md").write_text(
        f"# {name}\n\n"
        f"- Command: `{command}` (regenerate with `python experiments/bundle_results.py {name}`).\n"
        f"- Rendered at commit `{meta.get('git_commit') or 'unknown'}`; summarised and plotted at "
        f"`{_git('rev-parse', 'HEAD') or 'unknown'}`{' with uncommitted changes' if dirty else ''}.\n"
        f"- Measured: {meta.get('date', 'unknown')} on {meta['machine']['processor']}, "
        f"{platform.system()} ({len(meta['machine']['devices'])} JAX devices), JAX {meta['machine']['jax']}.\n"
        f"- Bundled: {datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds')}; "
        "images, EXRs and PDF figures stay in the full results folder, "
        f"`experiments/out/runs/{name}/`.\n",
        encoding="utf-8",
    )
    return kept


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help=f"runs to make (default: all of {', '.join(RUNS)})")
    args = parser.parse_args(argv)
    unknown = [n for n in args.names if n not in RUNS]
    if unknown:
        parser.error(f"unknown run(s) {', '.join(unknown)}; expected any of {', '.join(RUNS)}")
    from jaxrt.errors import JaxrtInputError

    for name in args.names or list(RUNS):
        print(f"== {name}", flush=True)
        try:
            print(f"kept in {bundle(name)}", flush=True)
        except JaxrtInputError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
