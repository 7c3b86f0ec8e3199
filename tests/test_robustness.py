"""The bad-input campaign as a standing suite (issue 28): every malformed or extreme
input of :mod:`jaxrt.testing.bad_inputs` exits 2 with one line naming its place and
no traceback; and signals during compilation and rendering stop the command with
exit 130, writing the image whenever samples were taken."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from jaxrt.image_io import read_exr
from jaxrt.testing.bad_inputs import CASES, run_case

CLASSES = ("scene YAML", "Mitsuba XML", "IES file", "environment map", "command-line flags",
           "experiment config", "fit config", "numerical extremes")  # fmt: skip


def test_the_table_covers_every_class_of_input():
    counts = {c: sum(case.cls == c for case in CASES) for c in CLASSES}
    assert set(case.cls for case in CASES) == set(CLASSES)
    assert min(counts.values()) >= 8, counts
    assert len({(case.cls, case.name) for case in CASES}) == len(CASES), "case names repeat"


@pytest.mark.parametrize("case", CASES, ids=[f"{c.cls}: {c.name}" for c in CASES])
def test_bad_input_is_refused_in_one_line_naming_its_place(case, tmp_path):
    outcome = run_case(case, tmp_path)
    assert outcome.held, f"{outcome.problems}\n{outcome.stderr[-3000:]}"


# --------------------------------------------------------------------------------------
# signals

SCENE = """\
camera: {fov: 40, look_at: {origin: [0, 0, 3], target: [0, 0, 0], up: [0, 1, 0]}}
film: {width: 16, height: 16, spp: 100000000}
integrator: {type: ao}
shapes:
  - {type: rectangle, material: {type: diffuse, reflectance: 0.5}}
  - {type: cube, transform: [{scale: 0.3}], material: {type: diffuse, reflectance: 0.5}}
"""


def _interrupt(tmp_path: Path, wait_for: str, signals: tuple[str, ...], cache: Path) -> tuple[int, str, Path]:
    """Run ``jaxrt render`` on a 16 x 16 ambient-occlusion scene of 1e8 spp, send
    `signals` 20 ms apart once stderr shows `wait_for`, and return (exit status,
    stderr, output path)."""
    scene = tmp_path / "scene.yaml"
    scene.write_text(SCENE)
    out = tmp_path / "out.exr"
    # JAX_LOG_COMPILES logs "Compiling jit(_sample_pass_<key>)" as the render pass's XLA compile starts.
    env = dict(os.environ, JAXRT_CACHE_DIR=str(cache), JAX_LOG_COMPILES="1")
    cmd = [sys.executable, "-m", "jaxrt.cli", "render", str(scene), "--out", str(out)]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    seen, ready = [], threading.Event()

    def read():
        for line in iter(proc.stderr.readline, ""):
            seen.append(line)
            if wait_for in line:
                ready.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert ready.wait(300), "".join(seen)
        for name in signals:
            proc.send_signal(getattr(signal, name))
            time.sleep(0.02)
        code = proc.wait(120)
    finally:
        proc.kill()
    reader.join(10)
    return code, "".join(seen), out


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory):
    """A compilation cache holding the scene's program, so that the render-phase
    tests reach their progress bar in seconds."""
    cache = tmp_path_factory.mktemp("cache")
    folder = tmp_path_factory.mktemp("warm")
    (folder / "scene.yaml").write_text(SCENE)
    env = dict(os.environ, JAXRT_CACHE_DIR=str(cache))
    subprocess.run([sys.executable, "-m", "jaxrt.cli", "render", "scene.yaml", "--spp", "1", "--quiet"],
                   cwd=folder, env=env, check=True, capture_output=True, timeout=300)  # fmt: skip
    return cache


def test_ctrl_c_twice_during_compilation_stops_after_the_first_pass(tmp_path):
    """Ctrl-C while XLA compiles the render pass (a cold cache) once gave a traceback
    from JAX's compiler or a segmentation fault; now the compile finishes, the
    first pass runs, and the render stops there: exit 130, the image written."""
    code, err, out = _interrupt(tmp_path, "Compiling jit(_sample_pass", ("SIGINT", "SIGINT"), tmp_path / "cold")
    assert code == 130, err
    assert "Traceback" not in err and "(interrupted)" in err, err
    image, meta = read_exr(out)
    assert 1 <= int(meta["spp"]) < 100000000 and np.isfinite(image).all()


@pytest.mark.parametrize("signals", [("SIGINT",), ("SIGTERM", "SIGINT", "SIGINT")], ids=["ctrl-c", "sigterm-then-ctrl-c-twice"])
def test_a_signal_during_rendering_writes_the_samples_taken(tmp_path, warm_cache, signals):
    """The second and third signals (20 ms apart) once landed in the EXR writer's
    import, and then, with the image written, in the interpreter's exit (exit -2)."""
    code, err, out = _interrupt(tmp_path, "render:", signals, warm_cache)
    assert code == 130, err
    assert "Traceback" not in err and "(interrupted)" in err, err
    image, meta = read_exr(out)
    assert 1 <= int(meta["spp"]) < 100000000 and np.isfinite(image).all() and image.max() > 0



def test_a_signal_while_jax_is_imported_stops_before_any_samples(tmp_path):
    """`import jaxrt` no longer imports JAX, so the command line's handlers are in
    place within a tenth of a second; SIGINT half a second in lands while JAX is
    imported (0.6-1 s) or the scene loads, before any samples, where it once gave a
    KeyboardInterrupt traceback."""
    (tmp_path / "scene.yaml").write_text(SCENE)
    proc = subprocess.Popen([sys.executable, "-m", "jaxrt.cli", "render", "scene.yaml", "--out", "out.exr"],
                            cwd=tmp_path, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        err = proc.communicate(timeout=120)[1]
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["jaxrt: interrupted before any samples were taken; nothing was written"], err
    assert not (tmp_path / "out.exr").exists()
