"""The edges of the stay-cable service: HTTP API, database, ingestion, jobs, CLI."""

import os

# The model's matrices are small (a few hundred DOFs): multi-threaded BLAS only
# adds contention (measured: modes() 5-15 ms single-threaded, 50-400 ms with the
# default threads on a loaded 2-core machine; docs/benchmarks.md). Set before
# numpy is first imported through the service; an explicit setting wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

__version__ = "0.1.0"
