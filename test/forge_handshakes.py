"""Test helper process: a stray node that forges handshakes on /cartpole/episode_ack.

On every episode start it sees (once per episode index) it publishes, in order: an ack for
that episode claiming to be the controller node `intruder` (a node that publishes no force),
an ack for episode + 1000 from `intruder`, a recorder progress from `intruder`, an ack without
an episode index, and a DiagnosticArray that is no episode event. With ``--as-controller`` it
also holds a /cartpole/force publisher (it never publishes on it), so the sim sees it as a
controller, and sends only acks for episode + 1000 and episode - 1 instead. Everything it sends
carries the run id given with ``--run-id RUN`` (the graph's, so the sim's handshake checks, not
its run check, must catch it). On SIGTERM it prints one JSON line: what it sent, by the kind
the sim should count it as.
"""
import json
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node

from cartpole_sim.runtime import protocol as proto
from cartpole_sim.runtime.process import run_node


class Forger(Node):
    def __init__(self, as_controller: bool, run_id: str) -> None:
        super().__init__("intruder")
        self.as_controller = as_controller
        self.frame_id = run_id
        self.pub = self.create_publisher(DiagnosticArray, proto.EPISODE_ACK_TOPIC, proto.HANDSHAKE_QOS)
        if as_controller:
            self.force = self.create_publisher(WrenchStamped, proto.FORCE_TOPIC, proto.HANDSHAKE_QOS)
        self.create_subscription(DiagnosticArray, proto.EPISODE_TOPIC, self.on_episode, proto.HANDSHAKE_QOS)
        self.seen: set[int] = set()
        self.sent = {"malformed": 0, "unknown_node": 0, "other_episode": 0, "duplicate": 0}

    def ack(self, episode: int, kind: str, **values) -> None:
        self.pub.publish(proto.episode_event(proto.ACK, episode, 0, frame_id=self.frame_id, **values))
        self.sent[kind] += 1

    def on_episode(self, msg: DiagnosticArray) -> None:
        event = proto.parse_episode_event(msg)
        if event is None or event["kind"] != proto.START or event["episode"] in self.seen:
            return
        ep = event["episode"]
        self.seen.add(ep)
        if self.pub.get_subscription_count() == 0:
            return  # not matched to the sim yet: what we sent now could be lost
        if self.as_controller:
            self.ack(ep + 1000, "other_episode", role=proto.CONTROLLER, node="intruder")
            if ep > 1:
                self.ack(ep - 1, "other_episode", role=proto.CONTROLLER, node="intruder")
            return
        self.ack(ep, "unknown_node", role=proto.CONTROLLER, node="intruder")
        self.ack(ep + 1000, "unknown_node", role=proto.CONTROLLER, node="intruder")
        self.pub.publish(proto.episode_event(proto.PROGRESS, 0, 0, frame_id=self.frame_id, role=proto.RECORDER,
                                             node="intruder",
                                             counts=json.dumps({proto.JOINT_STATES_TOPIC: 0})))
        self.sent["unknown_node"] += 1
        bad = proto.episode_event(proto.ACK, ep, 0, frame_id=self.frame_id, role=proto.CONTROLLER, node="intruder")
        bad.status[0].values = [v for v in bad.status[0].values if v.key != "episode"]
        self.pub.publish(bad)
        self.sent["malformed"] += 1
        other = DiagnosticArray(status=[DiagnosticStatus(name="something/else", message="ack")])
        other.header.frame_id = self.frame_id
        self.pub.publish(other)
        self.sent["malformed"] += 1

    def on_exit(self) -> None:
        print(json.dumps(self.sent), flush=True)


if __name__ == "__main__":
    argv = list(sys.argv)
    as_controller = "--as-controller" in argv
    argv = [a for a in argv if a != "--as-controller"]
    run_id = ""
    if "--run-id" in argv:
        i = argv.index("--run-id")
        run_id = argv[i + 1]
        del argv[i:i + 2]
    sys.exit(run_node("forge_handshakes", lambda: Forger(as_controller, run_id), argv))
