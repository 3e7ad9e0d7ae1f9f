"""Real-time factor of the Drake world with and without the tactile sensor and Meshcat.

Cases (rig, 1 ms lagged, polygon surfaces, the test can free on the table):
- squeeze: the fingers close on the can at 2 N and hold (diagrams/squeeze_can.yaml);
- free motion: the open gripper travels through the air beside the can.
Each runs with the sensor and without it (the same scene, the sensor disabled), and
with and without Meshcat (visualiser, contact forces, taxel publisher). The ratio is
the wall time with the sensor over the wall time without it, in the same run.
"""

from __future__ import annotations

import time
from pathlib import Path

from actor_drake.world.scenario import Keyframe, load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "diagrams" / "squeeze_can.yaml"
SQUEEZE_S = 0.5
FREE_S = 1.0


def _scenario(case: str, sensor: bool):
    scenario = load_scenario(SCENARIO)
    scenario.sensor.enabled = sensor
    if case == "squeeze":
        scenario.keyframes = [Keyframe(0.0, [0.0, 0.0, 0.25], 0.0, 0.14),
                              Keyframe(0.3, [0.0, 0.0, 0.25], 0.0, 0.0)]
    else:
        scenario.keyframes = [Keyframe(0.0, [0.0, 0.2, 0.35], 0.0, 0.14),
                              Keyframe(FREE_S, [0.25, -0.2, 0.30], 1.0, 0.05)]
    return scenario


def _wall_time(case: str, sensor: bool, meshcat) -> float:
    from pydrake.systems.analysis import Simulator

    from actor_drake.world.simulation import build_simulation

    diagram, _ = build_simulation(_scenario(case, sensor), meshcat)
    simulator = Simulator(diagram)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(SQUEEZE_S if case == "squeeze" else FREE_S)
    return time.perf_counter() - start


def main() -> None:
    from pydrake.geometry import Meshcat

    meshcat = Meshcat()
    print(f"{'case':<12} {'meshcat':<8} {'sim s':>6} {'no sensor':>10} {'sensor':>8} "
          f"{'RTF no sensor':>14} {'RTF sensor':>11} {'ratio':>6}")
    for case in ("squeeze", "free"):
        sim_s = SQUEEZE_S if case == "squeeze" else FREE_S
        for use_meshcat in (False, True):
            m = meshcat if use_meshcat else None
            if m is not None:
                m.Delete()
            base = _wall_time(case, False, m)
            with_sensor = _wall_time(case, True, m)
            print(f"{case:<12} {str(use_meshcat):<8} {sim_s:6.2f} {base:9.2f}s {with_sensor:7.2f}s "
                  f"{sim_s / base:14.3f} {sim_s / with_sensor:11.3f} {with_sensor / base:6.2f}")


if __name__ == "__main__":
    main()
