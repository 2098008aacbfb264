#!/usr/bin/env python3
"""Vision speed against OpenCV and imageproc on the same frames, in the same run, one thread.

Runs `cargo bench --bench vision` (which renders the seed course through the simulated camera,
times our detector per stage and writes its frames and figures), then times OpenCV's
GaussianBlur (5x5, sigma 1.4) + Canny and imageproc's canny (its own Gaussian, sigma 1.4) on
the red channel of the very same frames, and prints the ratios. OpenCV comes from pip
(opencv-python-headless) into target/bench-venv if it is missing; imageproc is built from
benches/imageproc, a crate of its own outside the project's build.

    python3 benches/vision_compare.py
"""
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET = ROOT / "target"
VENV = TARGET / "bench-venv"


def ensure_cv2():
    try:
        import cv2  # noqa: F401
        return None
    except ImportError:
        pass
    py = VENV / "bin" / "python"
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "opencv-python-headless", "numpy"],
                       check=True)
    return py


def main():
    py = ensure_cv2()
    if py is not None and Path(sys.prefix).resolve() != VENV.resolve():
        os.execv(str(py), [str(py), __file__] + sys.argv[1:])
    import cv2
    import numpy as np

    frames = TARGET / "vision-frames"
    figures = TARGET / "vision-bench.json"
    env = dict(os.environ, HEXAPOD_BENCH_FRAMES=str(frames), HEXAPOD_BENCH_JSON=str(figures))
    subprocess.run(["cargo", "bench", "--bench", "vision"], cwd=ROOT, env=env, check=True)
    ours = json.loads(figures.read_text())

    proc = subprocess.run(
        ["cargo", "run", "--release", "--quiet", "--manifest-path",
         str(ROOT / "benches" / "imageproc" / "Cargo.toml"), "--", str(frames)],
        cwd=ROOT, check=True, capture_output=True, text=True)
    imageproc = json.loads(proc.stdout)

    cv2.setNumThreads(1)
    print("\nOpenCV GaussianBlur 5x5 s1.4 + Canny, one thread, median per frame (µs):")
    print(f"{'size':<10} {'OpenCV':>10} {'imageproc':>10} {'our edges':>10} {'vs CV':>7} "
          f"{'vs ip':>7} {'our total':>10} {'vs CV':>7}")
    for name, fig in ours.items():
        paths = sorted(frames.glob(f"{fig['input']}_*.png"))
        imgs = []
        for p in paths:
            red = cv2.imread(str(p), cv2.IMREAD_COLOR)[:, :, 2]
            if fig["downsample"]:
                red = cv2.resize(red, (red.shape[1] // 2, red.shape[0] // 2),
                                 interpolation=cv2.INTER_AREA)
            imgs.append(np.ascontiguousarray(red))
        reps = 2000 if imgs[0].size < 20000 else 200
        times = []
        for img in imgs:
            start = time.perf_counter()
            for _ in range(reps):
                blur = cv2.GaussianBlur(img, (5, 5), 1.4)
                cv2.Canny(blur, 50, 120, L2gradient=False)
            times.append((time.perf_counter() - start) / reps * 1e6)
        cv = statistics.median(times)
        key = name.replace("×", "x")
        ip = imageproc.get(key, float("nan"))
        print(f"{name:<10} {cv:>10.1f} {ip:>10.1f} {fig['edges_us']:>10.1f} "
              f"{cv / fig['edges_us']:>6.2f}x {ip / fig['edges_us']:>6.2f}x "
              f"{fig['total_us']:>10.1f} {cv / fig['total_us']:>6.2f}x")
    print("\nratio > 1: ours is faster. 'our total' includes reference generation and goals.")


if __name__ == "__main__":
    main()
