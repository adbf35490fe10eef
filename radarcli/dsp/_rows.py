"""Products whose rows do not depend on the batch they are computed in.

Block processing must be bit-identical to cycle by cycle, so a bin's spectrum or
beam power must not change with the rows computed beside it. A matrix product
through BLAS does not guarantee that by itself.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Rows per BLAS call in :func:`row_product`.
ROW_CHUNK = 16


def row_product(a: NDArray[Any], b: NDArray[Any]) -> NDArray[Any]:
    """``a @ b`` for a batch of rows ``a`` (n, k), each row's result independent of n.

    BLAS rounds a row's sums differently depending on the product's shape
    (OpenBLAS takes gemv for one row, a small-matrix kernel below about 10^6
    multiply-adds and its blocked gemm above). So the rows go through BLAS in
    chunks of exactly :data:`ROW_CHUNK` (the last one zero-padded). In single
    precision that is not enough: OpenBLAS's sgemm kernels for AVX-512 (measured
    on an AMD EPYC, not on the Intel Xeon of the first tests) round a row
    differently by its position within the chunk, so float32 rows are computed
    in float64 (whose kernels round alike at every position on both) and rounded
    back to float32. A bin's spectrum is then the same whether it is computed
    alone, with its cycle or with a block of cycles.
    """
    n, k = a.shape
    single = np.result_type(a, b) == np.float32
    if single:
        a, b = a.astype(np.float64), b.astype(np.float64)
    pad = (-n) % ROW_CHUNK
    if pad:
        a = np.concatenate((a, np.zeros((pad, k), dtype=a.dtype)))
    out = np.matmul(a.reshape(-1, ROW_CHUNK, k), b).reshape(n + pad, b.shape[1])[:n]
    return out.astype(np.float32) if single else out
