"""The light core and its extras, the licence, and the shipped H-infinity design.

A missing extra is simulated in a fresh interpreter by ``sys.modules[name] = None`` (an import
of it then fails as if it were not installed)."""
from __future__ import annotations

import json
import pathlib
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from controllers.pressure_loop import (SHIPPED_DESIGN, HinfResult, LMIRegion, design_from_dict,
                                       design_pressure_loop, design_to_dict, shipped_design)

ROOT = pathlib.Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def _python(code: str, cwd, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd, timeout=timeout)


def _cli_without(modules, argv, cwd) -> subprocess.CompletedProcess:
    """``pamtwin ARGV`` in a fresh interpreter where ``modules`` cannot be imported."""
    code = ("import sys\n" + "".join(f"sys.modules[{m!r}] = None\n" for m in modules)
            + f"from pamtwin.cli.main import main\nsys.exit(main({list(argv)!r}))\n")
    return _python(code, cwd)


def _one_error_line(res: subprocess.CompletedProcess, extra: str, what: str) -> None:
    assert res.returncode == 2, (res.returncode, res.stderr[-2000:])
    assert res.stderr == f"pamtwin: error: {what} needs the {extra!r} extra: pip install 'pamtwin[{extra}]'\n"


# --------------------------------------------------------------------------- missing extras
def test_render_without_the_video_extra_names_it_before_any_work(tmp_path):
    res = _cli_without(["PIL", "imageio_ffmpeg"], ["render", "square-4bar", "-o", "x.mp4"], tmp_path)
    _one_error_line(res, "video", "render")
    # Pillow there (say from matplotlib), the encoder not: the MP4 is refused before the run, a still is not
    res = _cli_without(["imageio_ffmpeg"], ["render", "square-4bar", "-o", "x.mp4", "--duration", "0.1"], tmp_path)
    _one_error_line(res, "video", "render")
    assert list(tmp_path.iterdir()) == []


def test_sweep_without_the_sweep_extra_names_it(tmp_path):
    for missing in (["distributed"], ["matplotlib"]):
        res = _cli_without(missing, ["sweep", "robustness", "-o", "out"], tmp_path)
        _one_error_line(res, "sweep", "sweep")
        assert not (tmp_path / "out").exists()


def test_bench_without_the_gym_extra_names_it(tmp_path):
    res = _cli_without(["gymnasium"], ["bench", "--seconds", "0.01"], tmp_path)
    _one_error_line(res, "gym", "bench")


def test_compare_plot_without_matplotlib_names_the_plots_extra(tmp_path):
    run = subprocess.run([sys.executable, "-m", "pamtwin", "run", "--duration", "0.02", "-o", "a.mcap", "-q"],
                         capture_output=True, text=True, cwd=tmp_path, timeout=240)
    assert run.returncode == 0, run.stderr
    res = _cli_without(["matplotlib"], ["compare", "a.mcap", "a.mcap", "--plot", "figs"], tmp_path)
    _one_error_line(res, "plots", "drawing a figure")


def test_library_imports_name_their_extra(tmp_path):
    """For a library user the error is an ImportError too, with the same words."""
    code = ("import sys\nsys.modules['gymnasium'] = None\nsys.modules['control'] = None\n"
            "from pamtwin.extras import MissingExtra\n"
            "try:\n    import pamtwin.envs\nexcept ImportError as exc:\n"
            "    assert isinstance(exc, MissingExtra) and exc.extra == 'gym', exc\n    print(exc)\n"
            "from controllers.pressure_loop import shipped_design\n"
            "try:\n    shipped_design().to_statespace()\nexcept ImportError as exc:\n    print(exc)\n")
    res = _python(code, tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.splitlines() == [
        "pamtwin.envs needs the 'gym' extra: pip install 'pamtwin[gym]'",
        "a design as a python-control object needs the 'control' extra: pip install 'pamtwin[control]'"]


def test_synthesis_without_scs_uses_clarabel(tmp_path):
    """SCS is the `solvers` extra: without it the synthesis tries the solvers that are there."""
    code = ("import sys\nsys.modules['scs'] = None\nfrom controllers.hinf import LMIRegion, sdp_solvers, "
            "synthesize_hinf\nassert 'SCS' not in sdp_solvers(), sdp_solvers()\n"
            "r = synthesize_hinf(region=LMIRegion.half_plane(20.0))\nprint(r.solver.split()[0])\n")
    res = _python(code, tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip() == "CLARABEL"


def test_require_and_check_refuse_an_unknown_extra():
    from pamtwin.extras import check, require
    with pytest.raises(ValueError, match="not one of"):
        require("numpy", "nope", "x")
    with pytest.raises(ValueError, match="not one of"):
        check("numpy", "nope", "x")


# --------------------------------------------------------------------------- a run without cvxpy
def test_a_closed_loop_run_imports_no_cvxpy(tmp_path):
    code = ("import sys\nimport pamtwin.run, controllers, controllers.hinf, controllers.cascade\n"
            "assert 'cvxpy' not in sys.modules, 'import'\n"
            "from pamtwin.cli.main import main\n"
            "rc = main(['run', 'square-4bar', '--duration', '0.02', '-o', 'x.mcap', '-q'])\n"
            "print(rc, 'cvxpy' in sys.modules)\n")
    res = _python(code, tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip().splitlines()[-1] == "0 False"


def test_a_region_that_is_not_shipped_is_synthesized():
    shipped = design_pressure_loop(LMIRegion.disk(-100.0, 15.0), 1e-3)
    assert shipped.info["source"] == f"controllers/deploy/{SHIPPED_DESIGN}"
    assert design_pressure_loop().info["source"] == shipped.info["source"]       # the default request
    assert shipped_design(LMIRegion.disk(-100.0, 20.0), 1e-3) is None
    assert shipped_design(LMIRegion.disk(), 2e-3) is None
    assert shipped_design(LMIRegion.half_plane(20.0), 1e-3) is None
    other = design_pressure_loop(LMIRegion.disk(-100.0, 20.0), 1e-3)
    assert "source" not in other.info and other.region.description == "disk(center=-100.0, radius=20.0)"
    assert all(other.region.contains(z) for z in other.closed_loop_poles)


def test_old_names_are_the_runtime_module_s():
    import controllers
    import controllers.hinf as hinf
    import controllers.pressure_loop as pl
    for name in ("PressureLoop", "HinfResult", "LMIRegion", "HinfPlant", "closed_loop_matrices"):
        assert getattr(hinf, name) is getattr(pl, name)
    for name in ("PressureLoop", "HinfResult", "LMIRegion", "HinfPlant"):
        assert getattr(controllers, name) is getattr(pl, name)
    assert controllers.synthesize_hinf is hinf.synthesize_hinf
    assert {"synthesize_hinf", "unconstrained_hinf_gamma"} <= set(dir(controllers))


# --------------------------------------------------------------------------- the shipped design
def test_shipped_design_is_what_a_fresh_synthesis_gives():
    """The file pinned to the synthesis: same poles, level and controller (rewrite it with
    ``controllers.hinf.write_shipped_design`` after a change of the synthesis)."""
    from controllers.hinf import HinfPlant, certificate, synthesize_hinf
    fresh = synthesize_hinf(region=LMIRegion.disk(-100.0, 15.0), sample_time_s=1e-3)
    shipped = shipped_design()
    for key in ("closed_loop_poles", "discrete_closed_loop_poles", "discrete_equivalent_poles"):
        np.testing.assert_allclose(np.sort_complex(getattr(shipped, key)), np.sort_complex(getattr(fresh, key)),
                                   rtol=1e-5, err_msg=key)
    for key in ("AK", "BK", "CK", "DK", "AKd", "BKd", "CKd", "DKd"):
        np.testing.assert_allclose(getattr(shipped, key), getattr(fresh, key), rtol=1e-4, err_msg=key)
    assert shipped.gamma == pytest.approx(fresh.gamma, rel=1e-5)
    assert shipped.sample_time_s == 1e-3 and shipped.discrete_poles_in_region
    # and it holds on its own: poles by eigenvalues, the norm by a frequency sweep
    plant = HinfPlant.paper_pressure_plant()
    assert certificate(plant, shipped.AK, shipped.BK, shipped.CK, shipped.DK, shipped.region, shipped.gamma) is None


def test_design_data_round_trips_exactly():
    res = shipped_design()
    back, plant = design_from_dict(json.loads(json.dumps(design_to_dict(res))))
    assert isinstance(back, HinfResult)
    for key in ("AK", "BK", "CK", "DK", "AKd", "BKd", "CKd", "DKd", "closed_loop_poles",
                "discrete_closed_loop_poles", "discrete_equivalent_poles"):
        np.testing.assert_array_equal(getattr(back, key), getattr(res, key))
    assert (back.gamma, back.gamma_opt, back.solver, back.sample_time_s) == (res.gamma, res.gamma_opt, res.solver,
                                                                            res.sample_time_s)
    np.testing.assert_array_equal(plant.A, [[0.0]])
    with pytest.raises(ValueError, match="pamtwin-hinf-design"):
        design_from_dict({"format": "other"})


def test_shipped_design_steps_as_a_synthesized_one():
    """A pressure loop on the shipped design steps as on the design a synthesis gives (to rounding)."""
    from controllers.hinf import synthesize_hinf
    from controllers.pressure_loop import PressureLoop
    fresh = PressureLoop(synthesize_hinf(region=LMIRegion.disk(), sample_time_s=1e-3))
    shipped = PressureLoop(shipped_design())
    rng = np.random.default_rng(0)
    for ref, p in rng.uniform(2e5, 6e5, size=(200, 2)):
        assert shipped.step(ref, p) == pytest.approx(fresh.step(ref, p), rel=1e-5, abs=1e-3)


# --------------------------------------------------------------------------- licence and metadata
def test_licence_and_metadata():
    meta = PYPROJECT["project"]
    assert meta["license"] == "Apache-2.0"
    text = (ROOT / "LICENSE").read_text()
    assert text.split()[:4] == ["Apache", "License", "Version", "2.0,"] and "END OF TERMS AND CONDITIONS" in text
    assert not [c for c in meta["classifiers"] if c.startswith("License ::")]
    assert "Programming Language :: Python :: 3.11" in meta["classifiers"]
    assert "license: Apache-2.0" in (ROOT / "CITATION.cff").read_text().splitlines()
    assert "## [Unreleased]" in (ROOT / "CHANGELOG.md").read_text()
    requires = PYPROJECT["build-system"]["requires"]
    assert any(r.replace(" ", "").startswith("setuptools>=7") and int(r.split(">=")[1].split(".")[0]) >= 77
               for r in requires)


def test_extras_match_the_helper_and_the_core_stays_light():
    from pamtwin.extras import EXTRAS
    extras = PYPROJECT["project"]["optional-dependencies"]
    assert set(extras) == set(EXTRAS) | {"all", "test"}
    assert extras["all"] == [f"pamtwin[{','.join(EXTRAS)}]"]
    assert "pamtwin[all]" in extras["test"]
    core = {r.split(">")[0].split("[")[0].strip().lower() for r in PYPROJECT["project"]["dependencies"]}
    heavy = {"matplotlib", "imageio-ffmpeg", "pillow", "dask", "gymnasium", "control", "scs", "cvxpy"}
    assert not core & heavy, core & heavy
