"""Shared fixtures: small meshes made once per test session, one BLAS thread."""

import pytest
import scipy.linalg  # noqa: F401  (loads scipy's own BLAS, so that the limit below reaches it)
from threadpoolctl import threadpool_limits

from cre.fem.geometry import box, rectangle


@pytest.fixture(scope="session", autouse=True)
def one_blas_thread():
    """Every BLAS loaded (numpy's, scipy's) on one thread for the whole session.

    The tests' dense algebra is small (reduced bases, stage-2 fits), and on a
    shared two-core machine BLAS threads thrash (about 25 times slower).
    """
    with threadpool_limits(limits=1, user_api="blas"):
        yield


@pytest.fixture(scope="session")
def box_coarse():
    """Box 1.0 × 0.8 × 0.6 m, coarse linear tetrahedra."""
    return box(mesh_size=0.25)


@pytest.fixture(scope="session")
def rectangle_coarse():
    """Rectangle 1.0 × 0.5 m, coarse linear triangles."""
    return rectangle(lx=1.0, ly=0.5, mesh_size=0.15)


@pytest.fixture
def local_cluster():
    """A two-worker Dask cluster on this machine, for the ``--scheduler`` tests.

    Its workers run in their own processes, as on a real cluster. With the
    workers in this process (``processes=False``), a worker whose close fails
    after the scheduler has gone ends the interpreter with ``os._exit(1)``
    (distributed's ``worker._force_close``), and once took the whole test
    session with it without a word.
    """
    why = 'needs dask.distributed: pip install "dask[distributed]" (in the test extras)'
    distributed = pytest.importorskip("distributed", reason=why)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        yield cluster
