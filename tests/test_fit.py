"""jaxrt.fit and ``jaxrt fit``: recovery of known parameters, the step program traced
once, Adam's decorrelated keys, Ctrl-C, the results folder, and bad configs refused
in one line before anything renders."""

from __future__ import annotations

import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxrt
from jaxrt.errors import JaxrtInputError
from jaxrt.fitting import load_fit_config
from jaxrt.fitting.objective import Coordinates, Objective
from jaxrt.fitting.report import Report
from jaxrt.fitting.solve import run_fit
from jaxrt.image_io import read_image, write_image

SCENE = {
    "camera": {"fov": 45, "look_at": {"origin": [0, 1, 3.2], "target": [0, 0.9, 0], "up": [0, 1, 0]}},
    "film": {"width": 16, "height": 16, "spp": 4},
    "integrator": {"type": "path", "max_depth": 3, "rr": "off"},
    "materials": {"white": {"type": "diffuse", "reflectance": 0.7}, "red": {"type": "diffuse", "reflectance": [0.7, 0.1, 0.1]}},
    "shapes": [
        {"type": "rectangle", "material": "white", "transform": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 1.5}]},
        {"type": "rectangle", "material": "red", "transform": [{"scale": 1.5}, {"translate": [0, 1.5, -1.5]}]},
    ],
    "emitters": [{"type": "point", "position": [0.3, 1.4, 0.2], "intensity": [2.0, 1.5, 1.0]}],
}
TRUE = {"emitters[0].position": [0.3, 1.4, 0.2], "emitters[0].intensity": [2.0, 1.5, 1.0]}


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    import yaml

    folder = tmp_path_factory.mktemp("fit")
    (folder / "scene.yaml").write_text(yaml.safe_dump(SCENE))
    target = jaxrt.render(jaxrt.load_scene(SCENE, spp=256), seed=99, progress=False)
    write_image(folder / "target.exr", target.image)
    config = {
        "scene": str(folder / "scene.yaml"), "target": str(folder / "target.exr"),
        "parameters": {"emitters[0].intensity": {"init": [5, 3.75, 2.5]},
                       "emitters[0].position": {"init": [0.1, 1.2, 0.4]}},
        "spp": 4, "spp_max": 64, "max_steps": 60,
    }
    return folder, config


_LOWERINGS = []


def _count_lowerings(event: str, seconds: float, **_) -> None:
    # Every compile lowers its program first, whether XLA then compiles it or the
    # persistent cache has it; a retrace or a recompile of the step both count.
    if event == "/jax/core/compile/jaxpr_to_mlir_module_duration":
        _LOWERINGS.append(event)


jax.monitoring.register_event_duration_secs_listener(_count_lowerings)


@pytest.fixture(scope="module")
def fitted(problem, tmp_path_factory):
    """One Gauss-Newton fit, written to a results folder, with the render's trace
    count and the number of programs lowered so far after every step."""
    folder, config = problem
    cfg = load_fit_config(config)
    obj = Objective(cfg)
    traces, lowered = [], []

    def record(_):
        traces.append(obj.traces)
        lowered.append(len(_LOWERINGS))

    # jaxrt.fit's own steps, with the counts recorded beside the results folder's.
    report = Report(cfg, obj, tmp_path_factory.mktemp("out"))

    def record_and_write(result):
        record(result)
        report.write_history(result)

    result = run_fit(cfg, progress=False, objective=obj, on_step=record_and_write)
    report.finish(result)
    result.out = report.out
    return cfg, result, (traces, lowered), result


def test_gauss_newton_recovers_point_light_position_and_intensity(fitted):
    _, result, _, _ = fitted
    assert result.converged and not result.interrupted
    got = result.best_parameters
    rel = np.abs(got["emitters[0].intensity"] - TRUE["emitters[0].intensity"]) / TRUE["emitters[0].intensity"]
    assert rel.max() < 0.02, got
    # Within 0.5 % of the scene's size (the floor's diagonal, 3 sqrt(2)).
    assert np.linalg.norm(got["emitters[0].position"] - TRUE["emitters[0].position"]) < 0.005 * 3 * np.sqrt(2), got
    spps = [h["spp"] for h in result.history]
    assert spps[0] == 4 and spps[-1] == 64 and spps == sorted(spps)
    losses = [h["loss"] for h in result.history if h["spp"] == 4]
    # Gauss-Newton's accepted points only improve here.  Once converged, successive
    # losses differ only by the float32 rounding of the loss's sum (about 1e-7
    # relative), which goes either way: an exact order failed on a 1.5e-7 rise
    # after a change of one ulp in the renderer.  A real worsening is far larger.
    assert all(b <= a * (1 + 1e-6) for a, b in zip(losses, losses[1:])), losses
    assert losses[-1] < 0.1 * losses[0]


def test_the_step_is_traced_and_compiled_for_the_first_step_only(fitted):
    _, result, (traces, lowered), _ = fitted
    assert set(traces) == {traces[0]}, traces
    # Nothing is lowered after the first step: neither a retrace nor a recompile for
    # new input placements, across the spp changes too.
    assert set(lowered) == {lowered[0]}, lowered
    assert result.steps > 5 and len({h["spp"] for h in result.history}) == 3


def test_a_second_fit_of_the_same_problem_reads_its_programs_from_disk_without_tracing(problem, tmp_path):
    """``jaxrt fit`` files the solver's programs and the results folder's image
    program (jaxrt/fitting/programs.py): a later fit of the same problem, in a process
    that has traced nothing (a fresh Objective here), runs the same steps and renders
    the same images from the filed programs without tracing the render
    (tests/test_program_cache.py runs a filed LAPACK call, as the step's SVD is, in a
    fresh process)."""
    _, config = problem
    runs = []
    for i in range(2):
        cfg = load_fit_config(config, ["max_steps=3"])
        obj = Objective(cfg)
        result = run_fit(cfg, progress=False, objective=obj, program_cache=True)
        Report(cfg, obj, tmp_path / str(i)).finish(result, program_cache=True)
        runs.append((obj, result))
    (first_obj, first), (second_obj, second) = runs
    assert first_obj.traces > 0 and second_obj.traces == 0
    assert [h["loss"] for h in second.history] == [h["loss"] for h in first.history]
    for name, value in first.parameters.items():
        np.testing.assert_array_equal(second.parameters[name], value)
    for name in ("initial", "final"):
        np.testing.assert_array_equal(read_image(tmp_path / "1" / f"{name}.exr"), read_image(tmp_path / "0" / f"{name}.exr"))


def test_independent_samples_give_the_value_at_one_key_and_the_jacobian_at_the_other(problem):
    """The value and the Jacobian share one forward-mode pass over both keys
    (jaxrt/fitting/objective.py): each must come from its own key."""
    _, config = problem
    cfg = load_fit_config(config)
    obj = Objective(cfg)
    assert obj.decorrelated
    z = jnp.asarray(obj.coords.from_values({f.parameter.name: f.init for f in cfg.parameters}))
    args = obj.args(cfg.scene.scene, jax.random.key(3), jax.random.key(4), 4)

    def residual_at(field):
        return lambda zz, a: obj._residual(obj._image(zz, a.scene, getattr(a, field), a.spp), a)

    @jax.jit
    def both(zz, a):  # one program: the pass under test and the separate references
        references = (residual_at("key_value")(zz, a), residual_at("key_jacobian")(zz, a),
                      jax.jacfwd(residual_at("key_jacobian"))(zz, a))
        return obj._value_and_jacobian(zz, a), references

    (value, jac), (at_value, at_jacobian_key, jac_at_jacobian_key) = jax.device_get(both(z, args))
    np.testing.assert_allclose(value, at_value, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(jac, jac_at_jacobian_key, rtol=1e-4, atol=1e-6)
    assert not np.allclose(value, at_jacobian_key)


def test_the_filed_programs_key_holds_the_loss_and_the_bounds(problem):
    from jaxrt.fitting.programs import SolverPrograms

    _, config = problem

    def parts(*overrides):
        cfg = load_fit_config(config, overrides)
        programs = SolverPrograms(cfg, Objective(cfg), None, None, {}, None, None, program_cache=True)
        return programs.filer.parts, programs._solver_parts

    base = parts()
    assert parts() == base
    assert parts("loss=relative-l2") != base
    assert parts("parameters.emitters[0].intensity.upper=50") != base
    assert parts("solver=levenberg-marquardt") != base


def test_intermediate_stages_end_at_their_noise_level_with_the_same_answer(problem, fitted):
    """stage_exit: noise (the default) ends a stage below the last one once the next
    step is under a quarter of the estimate's standard error: fewer steps at 4 and 16
    spp than iterating to rtol there, and the last stage finds the same fixed point."""
    _, config = problem
    _, noise, _, _ = fitted
    tolerance = run_fit(load_fit_config(config, ["stage_exit=tolerance"]), progress=False)

    def early_steps(result):
        return sum(h["spp"] < 64 for h in result.history)

    assert tolerance.converged and early_steps(noise) < early_steps(tolerance), (early_steps(noise), early_steps(tolerance))
    # Both stop within the Cauchy tolerance (rtol 1e-4) of one 64-spp fixed point,
    # reached from starts one stage's noise apart: far below the 2 % recovery goal.
    for name, value in tolerance.best_parameters.items():
        np.testing.assert_allclose(noise.best_parameters[name], value, rtol=2e-3, atol=2e-3)


def test_fit_writes_history_images_and_plots(fitted):
    _, _, _, written = fitted
    summary = json.loads((written.out / "fit.json").read_text())
    assert summary["steps"] == written.steps and len(summary["history"]) == written.steps
    assert set(summary["history"][0]) == {"step", "loss", "gradient_norm", "spp", "seconds", "parameters"}
    assert set(summary["parameters"]) == set(TRUE)
    for name in ("target", "initial", "final"):
        assert (written.out / f"{name}.exr").is_file() and (written.out / f"{name}.png").is_file()
    for name in ("difference.exr", "difference.png", "loss.png", "parameters.png"):
        assert (written.out / name).is_file()


def test_adam_uses_fresh_independent_keys_and_ctrl_c_keeps_the_last_iterate(problem):
    _, config = problem
    cfg = load_fit_config({**config, "solver": "adam", "spp": 2, "learning_rate": 0.08, "max_steps": 200,
                           "parameters": {"emitters[0].intensity": {"init": [5, 3.75, 2.5]}}})
    obj = Objective(cfg)
    assert obj.decorrelated
    seen = []

    def stop_at_90(result):
        seen.append(result.history[-1]["loss"])
        if result.steps == 90:
            raise KeyboardInterrupt

    result = run_fit(cfg, progress=False, objective=obj, on_step=stop_at_90)
    assert result.interrupted and result.steps == 90
    # Adam's losses are single noisy draws: the iterate it reports is its last.
    assert result.best_loss == seen[-1]
    np.testing.assert_array_equal(result.best_parameters["emitters[0].intensity"],
                                  result.history[-1]["parameters"]["emitters[0].intensity"])
    # From 2.5x too bright, at rate 0.08 in log space, Adam overshoots to 0.8x by
    # step 30 and settles within a few per cent by step 80 (measured: 1.03, 1.007 at
    # steps 80 and 90).
    ratio = result.best_parameters["emitters[0].intensity"] / np.asarray(TRUE["emitters[0].intensity"])
    assert np.all(np.abs(ratio - 1) < 0.05), ratio


def test_coordinates_map_every_real_to_a_value_inside_the_bounds():
    c = Coordinates(("a", "b", "c", "d"), ((), (), (), ()), np.array([0.0, 1.0, -np.inf, -np.inf]),
                    np.array([np.inf, 3.0, 2.0, np.inf]))
    x = {"a": 0.5, "b": 2.5, "c": -4.0, "d": 7.0}
    z = c.from_values(x)
    back = c.to_values(jnp.asarray(z))
    for k, v in x.items():
        assert float(back[k]) == pytest.approx(v, rel=1e-5)
    far = c.to_values(jnp.asarray([-30.0, 30.0, 30.0, -30.0]))
    assert float(far["a"]) >= 0 and 1 <= float(far["b"]) <= 3 and float(far["c"]) <= 2


@pytest.mark.parametrize(
    "change, match",
    [
        ({"parameters": {"emitters[0].power": {"init": 1}}}, r"parameters.emitters\[0\].power: unknown scene parameter .* this scene has: emitters\[0\].position, emitters\[0\].intensity"),
        ({"parameters": {"emitters[0].intensity": {"init": [1, 2]}}}, r"parameters.emitters\[0\].intensity.init: expected shape \(3,\)"),
        ({"parameters": {"emitters[0].intensity": {"init": -1}}}, r"init: emitters\[0\].intensity must be >= 0"),
        ({"parameters": {"emitters[0].intensity": {"init": 3, "upper": 2}}}, r"init .* must lie strictly inside the bounds"),
        ({"parameters": {"emitters[0].intensity": {"init": 0}}}, r"must lie strictly inside the bounds \(0.0, inf\)"),
        ({"parameters": {"emitters[0].intensity": {"lower": 1}}}, r"parameters.emitters\[0\].intensity: missing required key 'init'"),
        ({"loss": "l1"}, r"loss: loss l1 is not a least-squares loss"),
        ({"solver": "levenberg-marquardt", "jacobian_samples": "independent"}, r"jacobian_samples: levenberg-marquardt"),
        ({"solver": "newton"}, r"solver: expected one of"),
        ({"spp": 0}, r"spp: expected an integer >= 1"),
        ({"downscale": 3}, r"downscale: the film \(16x16\) is not a whole multiple of 3"),
        ({"colour": 1}, r"unknown key 'colour'"),
    ],
)
def test_bad_config_is_refused_naming_the_key(problem, change, match):
    _, config = problem
    bad = {**config, **change}
    with pytest.raises(JaxrtInputError, match=match):
        load_fit_config(bad)


def test_target_of_the_wrong_size_or_with_nan_is_refused(problem, tmp_path):
    _, config = problem
    write_image(tmp_path / "small.exr", np.zeros((8, 8, 3), np.float32))
    with pytest.raises(JaxrtInputError, match=r"target: target is 8x8 pixels; expected the scene's film, 16x16"):
        load_fit_config({**config, "target": str(tmp_path / "small.exr")})
    nan = np.zeros((16, 16, 3), np.float32)
    nan[3, 4, 1] = np.nan
    write_image(tmp_path / "nan.exr", nan)
    with pytest.raises(JaxrtInputError, match="target has NaN or infinite pixels"):
        load_fit_config({**config, "target": str(tmp_path / "nan.exr")})


def test_cli_refuses_a_bad_parameter_in_one_line_with_exit_2(problem, tmp_path):
    import yaml

    _, config = problem
    path = tmp_path / "fit.yaml"
    path.write_text(yaml.safe_dump(config))
    run = subprocess.run(
        [sys.executable, "-m", "jaxrt.cli", "fit", str(path), "parameters.emitters[0].intensity.init=[1,1]"],
        capture_output=True, text=True, timeout=300,
    )
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jaxrt: error: ") and "expected shape (3,)" in lines[0]
    assert "Traceback" not in run.stderr


def test_black_lights_crossed_cones_and_8_bit_targets_are_refused(problem, tmp_path):
    import yaml

    _, config = problem
    scene = {**SCENE, "emitters": [
        {"type": "point", "position": [0.3, 1.4, 0.2], "intensity": 0.0},
        {"type": "spot", "position": [0, 2, 0], "direction": [0, -1, 0], "intensity": 3, "inner_angle": 10,
         "outer_angle": 30},
    ]}
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(scene))
    base = {**config, "scene": str(tmp_path / "scene.yaml")}
    with pytest.raises(JaxrtInputError, match=r"emitters\[0\].intensity is black in the scene file"):
        load_fit_config({**base, "parameters": {"emitters[0].intensity": {"init": 1.0}}})
    with pytest.raises(JaxrtInputError, match=r"inner angle \(35\) must be below the spot's outer angle \(30\)"):
        load_fit_config({**base, "parameters": {"emitters[1].inner_angle": {"init": 35}}})
    with pytest.raises(JaxrtInputError, match=r"must be below the outer angle's init \(20\)"):
        load_fit_config({**base, "parameters": {"emitters[1].inner_angle": {"init": 25},
                                                "emitters[1].outer_angle": {"init": 20}}})
    cfg = load_fit_config({**base, "parameters": {"emitters[1].inner_angle": {"init": 12}}})
    assert cfg.parameters[0].upper == pytest.approx(30.0, rel=1e-6)
    write_image(tmp_path / "target.png", np.zeros((16, 16, 3), np.float32))
    with pytest.raises(JaxrtInputError, match=r"target: expected a linear-radiance image \(.exr or .hdr\), got target.png"):
        load_fit_config({**config, "target": str(tmp_path / "target.png")})


def test_every_bundled_fit_config_loads_with_a_target_of_its_film_size():
    # The Mitsuba-format configs name parameters as mi.traverse does; each must
    # resolve to one of the scene's parameters, and every target must match its film.
    from pathlib import Path

    configs = sorted((Path(__file__).resolve().parents[1] / "configs").glob("fit-*.yaml"))
    assert len(configs) >= 9
    canonical = {}
    for config in configs:
        cfg = load_fit_config(config)
        assert cfg.target.shape == (cfg.scene.spec.height, cfg.scene.spec.width, 3), config.name
        assert np.all(np.isfinite(cfg.target)) and cfg.target.mean() > 0, config.name
        canonical[config.stem] = sorted(f.parameter.name for f in cfg.parameters)
    assert canonical["fit-area-mitsuba"] == ["lamp.radiance"]
    assert canonical["fit-spot-mitsuba"] == ["spot.cutoff_angle", "spot.intensity"]
    assert canonical["fit-point-mitsuba"] == ["bulb.intensity", "bulb.position"]
    assert canonical["fit-sky-point-mitsuba"] == ["bulb.intensity", "sky.radiance"]


@pytest.fixture(scope="module")
def environment_problem(tmp_path_factory):
    """A 16 x 8 environment map over a floor, at 8 x 8 pixels."""
    import yaml

    folder = tmp_path_factory.mktemp("envfit")
    write_image(folder / "env.exr", np.full((8, 16, 3), 0.8, np.float32))
    write_image(folder / "target.exr", np.full((8, 8, 3), 0.3, np.float32))
    scene = {**SCENE, "film": {"width": 8, "height": 8, "spp": 4}, "shapes": SCENE["shapes"][:1],
             "emitters": [{"type": "envmap", "file": str(folder / "env.exr")}]}
    (folder / "scene.yaml").write_text(yaml.safe_dump(scene))
    return {"scene": str(folder / "scene.yaml"), "target": str(folder / "target.exr"), "solver": "adam",
            "parameters": {"emitters[0].texels": {"init": [0.5, 0.6, 0.7]}}}


def test_derivatives_auto_takes_forward_mode_for_few_scalars_and_reverse_for_texels(problem, environment_problem):
    _, config = problem
    assert load_fit_config(config).derivatives == "forward"  # Gauss-Newton, 6 scalars
    assert load_fit_config({**config, "solver": "adam"}).derivatives == "forward"
    texels = load_fit_config(environment_problem)
    assert texels.derivatives == "reverse" and texels.parameters[0].init.shape == (8, 16, 3)
    np.testing.assert_allclose(texels.parameters[0].init[3, 5], [0.5, 0.6, 0.7])
    assert load_fit_config({**environment_problem, "derivatives": "forward"}).derivatives == "forward"
    with pytest.raises(JaxrtInputError, match=r"parameters: 384 fitted scalars .* use solver adam or bfgs"):
        load_fit_config({**environment_problem, "solver": "gauss-newton"})
    with pytest.raises(JaxrtInputError, match=r"derivatives: gauss-newton needs the Jacobian"):
        load_fit_config({**config, "derivatives": "reverse"})


def test_reverse_mode_loss_gradient_equals_forward_mode(problem):
    """Same keys, same loss: the adjoint passes at the Jacobian key give the gradient the
    forward-mode Jacobian gives, 2 J_b^T W (I_a - T) (independent keys, Adam's; shared
    keys differ only in which key the adjoint uses)."""
    samples = "independent"
    from jaxrt.sampling.rng import base_key

    _, config = problem
    grads = []
    for mode in ("forward", "reverse"):
        cfg = load_fit_config({**config, "solver": "adam", "derivatives": mode, "jacobian_samples": samples})
        obj = Objective(cfg)
        z = jnp.asarray(obj.coords.from_values({f.parameter.name: f.init for f in cfg.parameters}))
        key_b = base_key(8) if samples == "independent" else base_key(7)
        grads.append(jax.jit(jax.grad(obj.loss))(z, obj.args(cfg.scene.scene, base_key(7), key_b, 4)))
    np.testing.assert_allclose(np.asarray(grads[1]), np.asarray(grads[0]), rtol=2e-4, atol=1e-6)
