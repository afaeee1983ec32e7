"""Cost of the emulated sensors per plant tick, and of one sample of each device.

`run()` steps the quick-start `default_suite` (GPS 1 Hz, magnetometer, six CSS, FSS,
IMU and three tachometers at 10 Hz) with a 10 Hz plant tick, so every 10 Hz device
samples at every tick, and reports the mean wall time per tick (best of a few repeats,
to keep other load on a shared machine out of the figure): ``sensors_tick_us``,
``sensors_frames_per_tick``. It then steps each 10 Hz device of that suite alone over
the same ticks and reports the mean wall time of one of its samples (truth in, frames
out, through the device's compiled kernel): ``imu_sample_us``, ``mag_sample_us``,
``css_sample_us``, ``fss_sample_us``, ``tach_sample_us``.
"""

from __future__ import annotations

import time

import numpy as np

from sensors import default_suite
from sensors.synthetic import synthetic_truth

TICK_US = 100_000
SAMPLED = ("imu", "mag", "css", "fss", "tach")   # the devices with a figure of their own


def _best_s(step, truths, repeats: int) -> float:
    best_s = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for truth in truths:
            step(truth)
        best_s = min(best_s, time.perf_counter() - t0)
    return best_s


def run(n_ticks: int = 3000, repeats: int = 3) -> dict:
    truths = [synthetic_truth(k, TICK_US) for k in range(n_ticks)]
    best_s = np.inf
    n_frames = 0
    for r in range(repeats):
        suite = default_suite(run_seed=r, tick_us=TICK_US)
        t0 = time.perf_counter()
        n_frames = 0
        for truth in truths:
            n_frames += len(suite.step(truth))
        best_s = min(best_s, time.perf_counter() - t0)
    out = {"sensors_tick_us": best_s / n_ticks * 1e6, "sensors_frames_per_tick": n_frames / n_ticks}
    suite = default_suite(run_seed=0, tick_us=TICK_US)
    for name in SAMPLED:
        sensor = suite[name]
        sensor.step(truths[0])    # compile (or load the cached kernel) outside the timing
        out[f"{name}_sample_us"] = _best_s(sensor.step, truths, repeats) / n_ticks * 1e6
    return out


if __name__ == "__main__":
    print(run())
