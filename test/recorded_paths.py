"""A recorded drive for the tests: the sine y = 0.5·sin x logged every 5 cm with noise."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def recorded_sine(noise_m: float, seed: int = 0) -> dict[str, np.ndarray]:
    """x_m, y_m of y = 0.5·sin x every 5 cm over 12 m, ``noise_m`` of white noise on each."""
    rng = np.random.default_rng(seed)
    x = np.arange(0.0, 12.0, 0.05)
    return {'x_m': x + rng.normal(0.0, noise_m, x.size),
            'y_m': 0.5 * np.sin(x) + rng.normal(0.0, noise_m, x.size)}


def write_csv(file: Path, arrays: dict[str, np.ndarray]) -> Path:
    """``arrays`` (x_m, y_m) as a waypoints CSV at ``file`` (0.1 mm), which it returns."""
    file.write_text('x_m,y_m\n' + ''.join(f'{a:.4f},{b:.4f}\n' for a, b in
                                          zip(arrays['x_m'], arrays['y_m'], strict=True)))
    return file
