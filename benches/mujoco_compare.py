#!/usr/bin/env python3
"""MuJoCo on the same robot, the reference a user would reach for, next to our two models.

Exports the robot as URDF (`hexapodd urdf`) and the scripted tripod walk's 50 Hz joint targets
(`cargo run -p hexapod-sim --example tripod_targets`), builds a MuJoCo model from them (free
base, floor, position actuators of 50 N·m/rad and 0.4 N·m·s/rad capped at 0.94 N·m like the
rapier model's servos, no self-collision), checks that MuJoCo puts the standing feet where our
kinematics does (an independent reading of the URDF), walks it on one thread at 0.5 ms and
2 ms, and prints its real-time factor and walking speed next to `cargo bench --bench sim`'s.
MuJoCo comes from pip into target/bench-venv if it is missing.

    python3 benches/mujoco_compare.py
"""
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET = ROOT / "target"
VENV = TARGET / "bench-venv"
KP, KV, STALL, MU, FOOT = 50.0, 0.4, 0.94, 0.6, 0.008


def ensure_mujoco():
    try:
        import mujoco  # noqa: F401
        return None
    except ImportError:
        pass
    py = VENV / "bin" / "python"
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
    subprocess.run([str(py), "-m", "pip", "install", "-q", "mujoco", "numpy"], check=True)
    return py


def cargo(*args):
    return subprocess.run(["cargo", *args], cwd=ROOT, check=True, capture_output=True,
                          text=True).stdout


def build(mujoco, urdf, dt):
    spec = mujoco.MjSpec.from_string(urdf)
    spec.option.timestep = dt
    spec.option.gravity = [0.0, 0.0, -9.80665]
    spec.compiler.discardvisual = True
    body = spec.body("body")
    body.add_freejoint()
    for g in spec.geoms:
        g.contype, g.conaffinity = 1, 0
        g.friction = [MU, 0.005, 0.0001]
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[20, 20, 0.1],
                            contype=0, conaffinity=1, friction=[MU, 0.005, 0.0001])
    names = [j.name for j in spec.joints if j.name.endswith("_joint")]
    for n in names:
        a = spec.add_actuator(name=n + "_servo", target=n, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.set_to_position(kp=KP, kv=KV)
        a.forcelimited = True
        a.forcerange = [-STALL, STALL]
    return spec.compile(), names


def main():
    py = ensure_mujoco()
    if py is not None and Path(sys.prefix).resolve() != VENV.resolve():
        os.execv(str(py), [str(py), __file__] + sys.argv[1:])
    import mujoco
    import numpy as np

    urdf = cargo("run", "--release", "--quiet", "--", "urdf")
    rows = [list(map(float, line.split(","))) for line in
            cargo("run", "--release", "--quiet", "-p", "hexapod-sim", "--example",
                  "tripod_targets", "--", "10").splitlines()]
    legs = ["L1", "L2", "L3", "R1", "R2", "R3"]
    parts = ["coxa", "femur", "tibia"]
    order = [f"{l}_{p}_joint" for l in legs for p in parts]

    print("MuJoCo", mujoco.__version__, "— the scripted tripod walk, 10 s, one thread:")
    for dt in [0.0005, 0.002]:
        model, names = build(mujoco, urdf, dt)
        data = mujoco.MjData(model)
        qadr = [model.joint(n).qposadr[0] for n in order]
        act = [model.actuator(n + "_servo").id for n in order]
        data.qpos[qadr] = rows[0][1:]
        # Standing: the foot spheres at the model's normal feet, level, on the floor.
        mujoco.mj_kinematics(model, data)
        feet = [data.geom_xpos[[g for g in range(model.ngeom)
                                if model.geom_bodyid[g] == model.body(f"{l}_tibia").id
                                and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE][0]]
                for l in legs]
        lowest = min(f[2] for f in feet)
        data.qpos[2] = FOOT - lowest
        mujoco.mj_kinematics(model, data)
        if dt == 0.0005:
            normal = cargo("run", "--release", "--quiet", "--", "pose")
            print("  standing feet in MuJoCo (body frame, m):",
                  " ".join(f"{l} ({f[0]:.4f}, {f[1]:.4f}, {f[2] - data.qpos[2]:.4f})"
                           for l, f in zip(legs, feet)))
            print("  our standing pose, for comparison:\n   ",
                  "\n    ".join(normal.strip().splitlines()[:8]))
        per_tick = round(0.02 / dt)
        x0 = None
        start = time.perf_counter()
        for k, row in enumerate(rows[:-1]):
            data.ctrl[act] = row[1:]
            for _ in range(per_tick):
                mujoco.mj_step(model, data)
            if row[0] >= 1.5 and x0 is None:
                x0, t0 = data.qpos[0], data.time
        wall = time.perf_counter() - start
        speed = (data.qpos[0] - x0) / (data.time - t0)
        print(f"  dt = {dt * 1e3:.1f} ms: real-time factor {data.time / wall:.1f}×, "
              f"walking speed {speed:.4f} m/s (commanded 0.10), "
              f"final height {data.qpos[2]:.4f} m, lateral {data.qpos[1]:+.4f} m")

    print("\nOur models (cargo bench --bench sim):")
    out = subprocess.run(["cargo", "bench", "--bench", "sim"], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    for line in out.splitlines():
        if "real-time factor" in line:
            print(" ", line)


if __name__ == "__main__":
    main()
