"""sas_pipe.model.linalg: select's driver imports no SciPy, and SciPy's BLAS, loaded by the
solves' first use, runs on one thread like every solve's."""

import subprocess
import sys

CHECK = """
import sys
import sas_pipe.select.stage, sas_pipe.select.choices
assert "scipy.linalg" not in sys.modules, "the driver imported scipy.linalg"
from threadpoolctl import threadpool_info
from sas_pipe.model.linalg import routines
r = routines()
assert r is routines()
scipy_blas = [i for i in threadpool_info() if i["user_api"] == "blas" and "scipy" in i["filepath"]]
print(len(scipy_blas), sorted({i["num_threads"] for i in scipy_blas}))
"""


def test_the_driver_imports_no_scipy_and_scipy_blas_is_single_threaded():
    out = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    n, threads = out.stdout.split(" ", 1)
    assert int(n) >= 1 and threads.strip() == "[1]"   # SciPy's own OpenBLAS (its wheel's)
