"""The graph as a table: which nodes a GraphSpec starts, each one's command line, parameters and
environment (node_commands, graph_env), its topics and node names. One source of truth for
scripts/run_graph.py (through graph.run_graph, which starts and watches the processes) and
launch/cartpole.launch.py (which hands the same commands to ros2 launch).
"""
from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, field

from cartpole_sim.runtime import protocol as proto


class GraphError(RuntimeError):
    """A node failed, the graph did not finish in time, or a GraphSpec names no such graph."""


# controller name -> (module or path to a .py file, input topic kind)
CONTROLLERS = {
    "zero": ("cartpole_control.nodes.zero_node", "fixation"),
    "lqr": ("cartpole_control.nodes.lqr_node", "joint_states"),
    "hinf": ("cartpole_control.nodes.hinf_node", "fixation"),
    "excitation": ("cartpole_control.nodes.excitation_node", "fixation"),
    "sac": ("cartpole_control.nodes.sac_node", "fixation"),
    "mpc": ("cartpole_control.nodes.mpc_node", "fixation"),
    "scheduled": ("cartpole_control.nodes.scheduled_node", "fixation"),
}
SENSOR_IMAGES = {"true": "none", "depth": "depth", "rgb": "rgb"}
IMAGE_KINDS = {"none": (), "depth": ("depth",), "rgb": ("rgb",), "both": ("depth", "rgb")}
FASTDDS_PROFILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fastdds.xml")


@dataclass
class GraphSpec:
    controller: str = "lqr"
    sensor: str = "true"
    fixation: float = 1.0
    pole_model: str = "point_mass"
    episodes: int = 5
    mode: str = "lockstep"
    seed: int = 0
    # ROS_DOMAIN_ID; None: a free one (domains.py), reported in the summary's domain_id
    domain_id: int | None = None
    # the run's id in every message's frame id (run_identity.py); None: a new one per run
    run_id: str | None = None
    # True: join domain_id without holding it and without the sim's check for another graph
    # there (graphs put on one domain on purpose; the run id still keeps them apart)
    shared_domain: bool = False
    # SCHED_FIFO priority for every node in realtime mode (0: the default scheduler). Needs
    # root or CAP_SYS_NICE; without it the nodes run under the default scheduler.
    rt_priority: int = 0
    bag: str | None = None  # record the run into this new bag directory
    bag_chunk_size: int = 1 << 20
    bag_images: bool = True  # False: the bag leaves out camera images and camera info
    images: str | None = None  # none | depth | rgb | both; default: what the sensor needs
    # Serve the graph live over the Foxglove WebSocket protocol (cartpole_sim/live/view_node.py)
    # on 127.0.0.1:live_port; images at most live_image_rate_hz (0: every frame). The sim never
    # waits for it, at start-up neither.
    live: bool = False
    live_port: int = 8765
    live_image_rate_hz: float = 30.0
    sim_params: dict = field(default_factory=dict)  # extra sim node parameters
    controller_params: dict = field(default_factory=dict)


def _param(name: str, value) -> list[str]:
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, float):
        text = repr(value)
    elif isinstance(value, str):
        text = "'" + value.replace("'", "''") + "'"  # YAML string: `true` stays a string
    else:
        text = str(value)
    return ["-p", f"{name}:={text}"]


def _params(d: dict) -> list[str]:
    return ["--ros-args", "--log-level", "info"] + [x for k, v in d.items() for x in _param(k, v)]


def _yaml_list(items) -> str:
    return "[" + ",".join(f"'{i}'" for i in items) + "]"


def run_description(spec: GraphSpec) -> dict[str, str]:
    """What a bag of this graph records about its run (the recorder's custom_data): the cell,
    the mode, the seed, and each controller parameter as ``controller.<name>`` (a delay, a
    controller file, a probe), all as strings, as rosbag2's custom_data keeps them."""
    d = {"controller": spec.controller, "sensor": spec.sensor, "fixation": repr(float(spec.fixation)),
         "pole_model": spec.pole_model, "mode": spec.mode, "episodes": str(int(spec.episodes)),
         "seed": str(int(spec.seed))}
    d.update({f"controller.{k}": json.dumps(v) if not isinstance(v, str) else v
              for k, v in spec.controller_params.items()})
    return d


def graph_images(spec: GraphSpec) -> str:
    return spec.images or SENSOR_IMAGES[spec.sensor]


def graph_topics(spec: GraphSpec) -> list[str]:
    """The topics this graph publishes (what its recorder records; without the camera topics if
    not spec.bag_images)."""
    _, input_kind = CONTROLLERS[spec.controller]
    topics = [proto.CLOCK_TOPIC, proto.JOINT_STATES_TOPIC, proto.EPISODE_TOPIC,
              proto.EPISODE_ACK_TOPIC, proto.FORCE_TOPIC]
    images = graph_images(spec) if spec.bag_images else "none"
    if images != "none":
        topics.append(proto.CAMERA_INFO_TOPIC)
    if images in ("depth", "both"):
        topics.append(proto.DEPTH_TOPIC)
    if images in ("rgb", "both"):
        topics.append(proto.COLOR_TOPIC)
    if input_kind == "fixation":
        topics.append(proto.FIXATION_TOPIC)
    return topics


def live_topics(spec: GraphSpec) -> list[str]:
    """The topics a live view of this graph serves: what the graph publishes (every image it
    renders, whatever bag_images says) but the clock and the handshake acks."""
    topics = graph_topics(GraphSpec(**{**spec.__dict__, "bag_images": True}))
    return [t for t in topics if t not in (proto.CLOCK_TOPIC, proto.EPISODE_ACK_TOPIC)]


def graph_node_names(spec: GraphSpec) -> list[str]:
    """The guarded names (foreign_nodes.GUARDED) of the nodes the graph starts, one a node."""
    names = ["cartpole_sim", "*_controller"]
    if CONTROLLERS[spec.controller][1] == "fixation":
        names.append("cartpole_perception")
    if spec.bag:
        names.append("cartpole_recorder")
    return names


def node_commands(spec: GraphSpec, workdir: str, run_id: str = "") -> dict[str, list[str]]:
    """name -> argv of every process in the graph (every node of the run `run_id`)."""
    if spec.controller not in CONTROLLERS:
        raise GraphError(f"unknown controller {spec.controller!r}; one of {sorted(CONTROLLERS)}")
    if spec.sensor not in SENSOR_IMAGES:
        raise GraphError(f"unknown sensor {spec.sensor!r}; one of {sorted(SENSOR_IMAGES)}")
    module, input_kind = CONTROLLERS[spec.controller]
    py = [sys.executable, "-u", "-m"]
    sim = {"mode": spec.mode, "fixation": float(spec.fixation), "pole_model": spec.pole_model,
           "episodes": int(spec.episodes), "images": graph_images(spec), "seed": int(spec.seed),
           "summary_path": os.path.join(workdir, "summary.json"), "run_id": run_id,
           "graph_nodes": "" if spec.shared_domain else ",".join(graph_node_names(spec)),
           **spec.sim_params}
    # the first frame waits until its readers are matched: perception on true z or the oracle
    # read joint states, perception on images reads the image topic; the recorder reads all.
    # A live view is not counted: it reads these topics only after the first episode event.
    reads_joints = input_kind == "joint_states" or spec.sensor == "true"
    sim.setdefault("joint_state_subscribers", int(reads_joints) + bool(spec.bag))
    for kind, param in (("depth", "depth_subscribers"), ("rgb", "color_subscribers")):
        if kind in IMAGE_KINDS[graph_images(spec)]:
            sim.setdefault(param, int(input_kind == "fixation" and spec.sensor == kind)
                           + bool(spec.bag and spec.bag_images))
    if input_kind == "fixation":
        sim.setdefault("perception_nodes", 1)  # the sim awaits its start acks too (protocol.py, step 1)
    cmds = {}
    if spec.bag:
        # Started first; the sim waits for its ack before the first frame.
        sim["recorders"] = 1
        cmds["recorder"] = py + ["cartpole_sim.bags.recorder_node"] + _params(
            {"bag": os.path.abspath(spec.bag), "chunk_size": int(spec.bag_chunk_size), "run_id": run_id,
             "stats_path": os.path.join(workdir, "recorder_stats.json"),
             "custom_data": json.dumps(run_description(spec))}) + ["-p", "topics:=" + _yaml_list(graph_topics(spec))]
    if spec.live:
        # Started before the sim, like the recorder, but no recorder: no acks, no flow control,
        # and none of the readers the sim or perception wait for at start (it reads their
        # topics only once the first episode event shows the graph assembled).
        cmds["live_view"] = py + ["cartpole_sim.live.view_node"] + _params(
            {"port": int(spec.live_port), "fixation": float(spec.fixation),
             "image_rate_hz": float(spec.live_image_rate_hz),
             "stats_path": os.path.join(workdir, "live_stats.json"), "run_id": run_id}) + ["-p", "topics:=" + _yaml_list(live_topics(spec))]
    cmds["sim"] = py + ["cartpole_sim.nodes.sim_node"] + _params(sim)
    if input_kind == "fixation":
        # perception takes its input only once every /cartpole/fixation reader has matched
        # (the controller and, with a bag, the recorder), so no fixation is published unheard
        cmds["perception"] = py + ["cartpole_perception.perception_node"] + _params(
            {"sensor": spec.sensor, "fixation": float(spec.fixation),
             "fixation_readers": 1 + bool(spec.bag), "run_id": run_id,
             "stats_path": os.path.join(workdir, "perception_stats.json")})
    ctrl = {"stats_path": os.path.join(workdir, "controller_stats.json"), "run_id": run_id,
            **spec.controller_params}
    if spec.controller in ("lqr", "hinf", "sac", "mpc", "scheduled"):  # the model-based and the shipped controllers
        ctrl["pole_model"] = spec.pole_model
    if spec.controller in ("hinf", "sac", "mpc", "scheduled"):
        ctrl.setdefault("sensor", spec.sensor)
        ctrl.setdefault("fixation", float(spec.fixation))
    if spec.controller == "excitation":
        ctrl.setdefault("seed", int(spec.seed))
    cmds["controller"] = (py[:-1] if module.endswith(".py") else py) + [module] + _params(ctrl)
    return cmds


def graph_env(domain_id: int, shared_domain: bool = False) -> dict:
    """The nodes' environment: the domain, discovery on this host, Fast DDS with the package's
    profile, and, for a graph on a shared domain, the deep reader histories (protocol.reader_qos)."""
    env = dict(os.environ)
    env.update({"ROS_DOMAIN_ID": str(domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp", "PYTHONUNBUFFERED": "1",
                "FASTRTPS_DEFAULT_PROFILES_FILE": FASTDDS_PROFILE,
                proto.SHARED_DOMAIN_ENV: "1" if shared_domain else "0"})
    return env
