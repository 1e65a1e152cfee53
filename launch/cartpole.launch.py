"""One cartpole graph under ros2 launch: the sim, the perception node (image sensors), a controller
and, with bag:=DIR, the recorder.

The nodes and their parameters are exactly those scripts/run_graph.py starts
(cartpole_sim/runtime/node_table.py: node_commands), so the handshakes (who waits for whom at start, the
lockstep's readers) hold as they do there. The graph holds its ROS_DOMAIN_ID for as long as the
launch runs (cartpole_sim/runtime/domains.py): domain_id:=N takes that id (refused if another graph on
this host holds it), left empty a free one is taken and logged. When the sim has run its
episodes it exits and the launch shuts the other nodes down; Ctrl-C stops them all.

  ros2 launch launch/cartpole.launch.py                                   # H-infinity on true z
  ros2 launch launch/cartpole.launch.py controller:=sac sensor:=depth fixation:=0.9 episodes:=20
  ros2 launch launch/cartpole.launch.py controller:=hinf sensor:=rgb mode:=realtime bag:=bags/mine
  ros2 launch launch/cartpole.launch.py --show-args                       # every argument
  # installed with colcon: ros2 launch visual_cartpole cartpole.launch.py ...

Then, from another terminal with the logged ROS_DOMAIN_ID: ros2 topic list, ros2 topic echo
/cartpole/episode, ros2 node list.
"""
import os
import shutil
import tempfile

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, LogInfo, OpaqueFunction, RegisterEventHandler
from launch.actions import ExecuteProcess
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration

from cartpole_sim.cells import SENSORS
from cartpole_sim.runtime.graph import WORK_ROOT, hold_domain
from cartpole_sim.runtime.node_table import CONTROLLERS, GraphSpec, graph_env, node_commands
from cartpole_sim.plant.model import POLE_MODELS
from cartpole_sim.runtime.run_identity import new_run_id

ARGUMENTS = (
    ("controller", "hinf", f"the controller node: one of {sorted(CONTROLLERS)}"),
    ("sensor", "true", f"what the controller's z comes from: one of {list(SENSORS)}"),
    ("fixation", "1.0", "the fixation height l0 [m], in (0, 1]"),
    ("pole_model", "point_mass", f"the simulated pole: one of {list(POLE_MODELS)}"),
    ("episodes", "5", "episodes the sim runs before the graph shuts down"),
    ("mode", "lockstep", "lockstep (the sim waits for each force) or realtime (50 Hz wall clock)"),
    ("seed", "0", "seed of the initial states"),
    ("domain_id", "", "ROS_DOMAIN_ID to hold (empty: a free one, logged)"),
    ("bag", "", "record the run into this new bag directory (empty: no recording)"),
)


def _graph(context):
    get = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    spec = GraphSpec(controller=get["controller"], sensor=get["sensor"], fixation=float(get["fixation"]),
                     pole_model=get["pole_model"], episodes=int(get["episodes"]), mode=get["mode"],
                     seed=int(get["seed"]), domain_id=int(get["domain_id"]) if get["domain_id"] else None,
                     bag=os.path.abspath(get["bag"]) if get["bag"] else None)
    run_id = new_run_id()
    lease = hold_domain(spec, run_id)  # raises DomainInUse when another graph holds the id
    os.makedirs(WORK_ROOT, exist_ok=True)
    workdir = tempfile.mkdtemp(prefix=f"{os.getpid()}_", dir=WORK_ROOT)
    cmds = node_commands(spec, workdir, run_id)
    env = graph_env(lease.domain_id)
    sim = None
    actions = [LogInfo(msg=f"cartpole graph: ROS_DOMAIN_ID={lease.domain_id}, run {run_id}, nodes {', '.join(cmds)}")]
    for name, argv in cmds.items():
        proc = ExecuteProcess(cmd=argv, name=name, env=env, output="screen", sigterm_timeout="20")
        sim = proc if name == "sim" else sim
        actions.append(proc)

    running = [len(cmds)]

    def node_exited(event, context):
        # Freed once the last node has exited, not at Shutdown: the nodes write their stats into
        # workdir as they stop, and the domain stays held while any of them is still on it.
        running[0] -= 1
        if running[0] == 0:
            lease.release()
            shutil.rmtree(workdir, ignore_errors=True)

    actions += [
        RegisterEventHandler(OnProcessExit(target_action=sim, on_exit=[
            LogInfo(msg="cartpole graph: the sim exited; stopping the other nodes"),
            EmitEvent(event=Shutdown(reason="the sim exited"))])),
    ] + [RegisterEventHandler(OnProcessExit(target_action=proc, on_exit=node_exited))
         for proc in actions if isinstance(proc, ExecuteProcess)]
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([DeclareLaunchArgument(name, default_value=default, description=text)
                              for name, default, text in ARGUMENTS] + [OpaqueFunction(function=_graph)])
