"""Range windows: ``scipy.signal.get_window``, without importing SciPy's signal for the common ones.

Importing ``scipy.signal`` (and the ``scipy.stats`` and ``scipy.interpolate`` it pulls in)
takes 0.3-0.4 s, a quarter of a ``radarcli process`` run of a 200-cycle recording, and
the pipeline needs only its window. The sums of cosines below (the windows radar range
processing uses) are computed here as ``scipy.signal.windows.general_cosine`` computes
them, term by term in the same order, so they are the same float64 values bit for bit
(``tests/dsp/test_windows.py`` compares every one with SciPy's). Any other spec (another
name, a tuple with parameters such as ``("kaiser", 8.0)``) goes to SciPy, imported then.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Coefficients ``a_k`` of ``w = sum_k a_k cos(k x)``, ``x`` from -pi to pi (SciPy's values).
COSINE_SUMS: dict[str, tuple[float, ...]] = {
    "boxcar": (1.0,),
    "hann": (0.5, 0.5),
    "hamming": (0.54, 1.0 - 0.54),
    "blackman": (0.42, 0.50, 0.08),
    "nuttall": (0.3635819, 0.4891775, 0.1365995, 0.0106411),
    "blackmanharris": (0.35875, 0.48829, 0.14128, 0.01168),
    "flattop": (0.21557895, 0.41663158, 0.277263158, 0.083578947, 0.006947368),
}


def get_window(window: Any, length: int) -> NDArray[np.float64]:
    """``scipy.signal.get_window(window, length)``: the periodic window (DFT-even).

    Raises ValueError or TypeError, as SciPy does, for a spec it does not know.
    """
    coefficients = COSINE_SUMS.get(window) if isinstance(window, str) else None
    if coefficients is None or isinstance(length, bool) or not isinstance(length, int | np.integer):
        import scipy.signal  # slow to import: see the module docstring

        return np.asarray(scipy.signal.get_window(window, length), dtype=np.float64)
    length = int(length)
    if length < 1:
        raise ValueError(f"Parameter Nx={length} is not a positive integer")
    if length == 1 or window == "boxcar":
        return np.ones(length)
    # SciPy's general_cosine for sym=False: one point more, the last dropped
    x = np.linspace(-np.pi, np.pi, length + 1)
    w = np.zeros(length + 1)
    for k, a in enumerate(coefficients):
        w += a * np.cos(k * x)
    return w[:-1]
