"""The delay study's graph check (issue 34, item 3): a few of its cells run through the ROS
graph with the controller node's ``delay`` parameter, beside the same controller in-process
from the same seed (cartpole_control/studies/delay_study.py). On true z the two are the same
loop step for step (test/test_delay.py); on images the CNN's estimates may differ in the last
bits between machines, so compare within standard errors."""
from __future__ import annotations

import os

from cartpole_sim.plant.episode import score
from cartpole_sim.runtime.graph import GraphSpec, run_graph

from cartpole_control.studies.delay_study import in_process, linear_controllers
from cartpole_control.synthesis.hinf import save_controller

# (sensor, l0, delay, controller): each controller at a delay where it still balances some
PICKS = (("true", 1.0, 2, "sac"), ("true", 0.8, 2, "hinf"), ("true", 0.8, 2, "hinf_delay_aware"),
         ("depth", 1.0, 1, "hinf"))


def graph_rows(store_dir: str, episodes: int, seed: int = 0, picks=PICKS) -> list[dict]:
    rows = []
    for sensor, l0, d, name in picks:
        ctrl, K, rec = linear_controllers(sensor, l0, d)[name]
        params = {"delay": d}
        if name == "hinf_delay_aware":
            path = os.path.join(store_dir, "controllers", f"hinf_delay{d}_{sensor}_l0_{l0:.2f}.json")
            save_controller(path, K, {"kind": "hinf_delay_aware", "sensor": sensor, "fixation": l0,
                                      "pole_model": "point_mass", "delay": d, **rec})
            params["controller_path"] = path
        r = run_graph(GraphSpec(controller="sac" if name == "sac" else "hinf", sensor=sensor, fixation=l0,
                                episodes=episodes, seed=seed, controller_params=params), timeout_s=3600)
        rewards = [x["steps"] for x in r["results"]]
        mine = in_process(ctrl, sensor, l0, d, episodes, seed)
        g = score(rewards)
        rows.append({"sensor": sensor, "l0": l0, "delay": d, "controller": name, "episodes": episodes,
                     "mean_reward": g["mean_reward"], "stderr": g["stderr"], "success_rate": g["success_rate"],
                     "in_process": mine["mean_reward"], "in_process_se": mine["stderr"],
                     "same_rewards": [int(x) for x in mine["rewards"]] == [int(x) for x in rewards]})
    return rows
