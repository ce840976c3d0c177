"""Designs (and so runs) do not depend on the machine's thread count."""
import os
import subprocess
import sys

import pytest

_SCRIPT = """
from controllers import design_gpc, synthesize_hinf
d = design_gpc(horizon=300, lam=0.09, error_units="rad")
h = synthesize_hinf()
print(d.K.tobytes().hex()[:4000], h.AKd.tobytes().hex(), h.DKd.tobytes().hex())
"""


def _design_bytes(threads: int) -> str:
    env = dict(os.environ, OPENBLAS_NUM_THREADS=str(threads), OMP_NUM_THREADS=str(threads),
               MKL_NUM_THREADS=str(threads))
    return subprocess.run([sys.executable, "-c", _SCRIPT], capture_output=True, text=True, env=env,
                          check=True).stdout


def test_gpc_and_hinf_designs_are_bit_identical_for_any_thread_count():
    one = _design_bytes(1)
    assert one and one == _design_bytes(max(2, os.cpu_count() or 2))


def test_the_limit_is_lifted_after_the_design():
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from controllers import design_gpc
    before = [p["num_threads"] for p in threadpoolctl.threadpool_info()]
    design_gpc(horizon=50)
    assert [p["num_threads"] for p in threadpoolctl.threadpool_info()] == before
