"""The hexapod controller for notebooks: kinematics, gait, vision and navigation from the Rust
crates (the source of truth), and MCAP logs written by ``hexapodd`` as numpy arrays.

    import hexapod
    hexapod.kinematics.ik(targets, "L1")
    hexapod.vision.detect(image)
    hexapod.gait.walk(0.05, 0.0, 0.0, duration=2.0)
    hexapod.nav.astar(0, 8)
    hexapod.sim.walk(0.05, 0.0, 0.0, duration=5.0)
    hexapod.log.read("hexapod-sim.mcap")
    hexapod.campaign.run(runs=8, seed=1)            # or backend="ray"
    hexapod.gait.search(trials=64)                  # or backend="ray" (Ray Tune)
"""

from . import campaign, gait, kinematics, log, nav, sim, vision

__all__ = ["campaign", "gait", "kinematics", "log", "nav", "sim", "vision"]
