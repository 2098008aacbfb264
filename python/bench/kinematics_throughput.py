"""Throughput of the vectorized kinematics from Python: 100 000 targets through one call.

Prints the time per target, to compare with the Rust benchmark (`cargo bench --bench
kinematics`: `ik/six_legs_body_frame` and `fk/six_feet_body_frame` time six legs per
iteration). Run it with the package installed:

    python python/bench/kinematics_throughput.py
"""

import time

import numpy as np

import hexapod

N = 100_000


def best_of(f, repeat=5):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main():
    s = hexapod.kinematics.standing()
    rng = np.random.default_rng(0)
    feet = s["feet"][np.newaxis] + rng.uniform(-0.02, 0.02, size=(N // 6 + 1, 6, 3))
    feet = feet[: N // 6]
    one_leg = s["feet"][0] + rng.uniform(-0.02, 0.02, size=(N, 3))
    q_one, ok = hexapod.kinematics.ik(one_leg, "L1")
    assert ok.all()
    q_all, ok_all = hexapod.kinematics.ik_all(feet)
    assert ok_all.all()
    rows = [
        ("ik, one leg", N, lambda: hexapod.kinematics.ik(one_leg, "L1")),
        ("fk, one leg", N, lambda: hexapod.kinematics.fk(q_one, "L1")),
        ("ik_all, six legs", feet.shape[0] * 6, lambda: hexapod.kinematics.ik_all(feet)),
        ("fk_all, six legs", feet.shape[0] * 6, lambda: hexapod.kinematics.fk_all(q_all)),
    ]
    print(f"{'call':<18}{'targets':>9}{'total ms':>10}{'ns/target':>11}")
    for name, n, f in rows:
        t = best_of(f)
        print(f"{name:<18}{n:>9}{t * 1e3:>10.2f}{t / n * 1e9:>11.1f}")


if __name__ == "__main__":
    main()
