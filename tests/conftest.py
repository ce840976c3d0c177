import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"


def run_cli(*args, timeout=300, **kw):
    """Run ``python -m pamtwin ARGS`` in a subprocess; returns CompletedProcess."""
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    return subprocess.run([sys.executable, "-m", "pamtwin", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=kw.get("cwd", ROOT))


@pytest.fixture
def cli():
    return run_cli


def needs_shared_data(sub: str):
    path = SHARED_DATA / sub
    return pytest.mark.skipif(not path.exists(), reason=f"hardware data folder {path} is absent (public recordings "
                                                        f"are not shipped with the project)")


@pytest.fixture(scope="module")
def gl():
    """The first GL backend that renders off-screen here, or a skip saying why none does."""
    from pamtwin.render import BACKENDS, probe_backend
    why = {}
    for b in BACKENDS:
        ok, reason = probe_backend(b)
        if ok:
            return b
        why[b] = reason
    pytest.skip("no OpenGL backend can render off-screen here (" + "; ".join(f"{b}: {r}" for b, r in why.items())
                + "); install libegl1 libgl1 libosmesa6")


def _ideal_as_measured(name: str) -> list[str]:
    """The controller settings the ideal profile's documented numbers were measured with (before the shipped
    defaults became the paper's design read consistently): the radian GPC, the pressure-reference feedforward
    on and a design payload of 2 kg where the scenario does not name one."""
    from pamtwin.run.scenario import load_scenario
    sets = ["controller.gpc_error_units=rad", "controller.pressure_feedforward=true"]
    if "nominal_payload_kg" not in load_scenario(name).controller:
        sets.append("controller.nominal_payload_kg=2.0")
    return sets


@pytest.fixture(scope="session")
def ideal_as_measured():
    """:func:`_ideal_as_measured`, for the test modules (conftest is not importable under importlib mode)."""
    return _ideal_as_measured


@pytest.fixture
def refused(capsys):
    """``refused(argv, needle)``: the command line ``pamtwin ARGV`` exits 2 with one line holding ``needle`` and
    no traceback; returns that line."""
    from pamtwin.cli.main import main

    def check(argv, needle):
        assert main([str(a) for a in argv]) == 2
        err = capsys.readouterr().err
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and "Traceback" not in err, err
        assert needle in lines[0], lines[0]
        return lines[0]
    return check
