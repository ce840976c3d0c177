"""Twins are safe across threads: creating and closing twins never disturbs one that is stepping."""
import threading

import numpy as np

from pamtwin import Twin


def trajectory(tw: Twin, n: int = 300) -> np.ndarray:
    tw.reset(angle_rad=0.0, pressures_pa=[4e5, 3.5e5])
    out = np.empty((n, 3))
    for k in range(n):
        tw.step([6.5, 4.0] if (k // 50) % 2 == 0 else [4.0, 6.5])
        p = tw.pressures_pa()
        out[k] = (tw.angle_rad, p[0], p[1])
    return out


def test_stepping_while_another_thread_creates_and_closes_twins():
    with Twin() as tw:
        alone = trajectory(tw)
        for trial in range(20):
            stop = threading.Event()
            errors = []

            def churn():
                try:
                    while not stop.is_set():
                        other = Twin()
                        other.step([5.5, 4.5])
                        other.close()
                except BaseException as exc:   # reported below, in the test's thread
                    errors.append(exc)

            th = threading.Thread(target=churn)
            th.start()
            try:
                got = trajectory(tw)
            finally:
                stop.set()
                th.join()
            assert not errors, errors
            assert np.array_equal(got, alone), f"trial {trial}: trajectory differs"
