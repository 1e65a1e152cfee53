"""A test-only controller process that misbehaves on purpose, then balances.

Episode 1 only: before answering its first frame it sends a force stamped 123 ns (after
frame 0, matching no frame) and one stamped far in the future (2e9 s: it must not block the
forces that follow); before answering frame 3 it sends a force stamped with frame 2's stamp
(stale); its
answers to frames 1..6 are NaN, +inf, -inf, 1e9 (all to be rejected), 50 and -50 N (to be
clamped); frame 8 gets no answer at all (the sim's lockstep timeout must step on). All other
frames get the oracle LQR's answer.
"""
import sys

from geometry_msgs.msg import WrenchStamped

from cartpole_control.nodes.controller_node import ControllerNode
from cartpole_control.synthesis.lqr import LqrController
from cartpole_sim.runtime import protocol as proto
from cartpole_sim.runtime.process import run_node

BAD = [float("nan"), float("inf"), float("-inf"), 1e9, 50.0, -50.0]
SILENT_FRAME = 8


class Faulty:
    def __init__(self):
        self.lqr = LqrController()
        self.frame = 0
        self.episode = 0

    def reset(self):
        self.frame = 0
        self.episode += 1

    def act(self, state):
        self.frame += 1
        if self.episode == 1 and 1 <= self.frame <= len(BAD):
            return BAD[self.frame - 1]
        return self.lqr.act(state)


class FaultyNode(ControllerNode):
    def __init__(self):
        super().__init__("faulty_controller", lambda node: Faulty(), "joint_states")

    def on_joint_states(self, msg):
        c = self.controller
        if c.episode == 1 and c.frame == 0:
            odd = WrenchStamped()
            odd.header.frame_id = self.frame_id  # of this run: the sim's stamp checks, not its run check, must catch it
            proto.to_stamp(odd.header.stamp, 123)  # no frame ever has this stamp
            odd.wrench.force.x = 10.0
            self.pub.publish(odd)
            future = WrenchStamped()
            future.header.frame_id = self.frame_id
            future.header.stamp.sec = 2_000_000_000  # no frame will have this stamp for 63 years
            future.wrench.force.x = -10.0
            self.pub.publish(future)
        if c.episode == 1 and c.frame == 2:
            stale = WrenchStamped()
            stale.header.frame_id = self.frame_id
            proto.to_stamp(stale.header.stamp, proto.stamp_ns(msg.header.stamp) - 20_000_000)
            stale.wrench.force.x = 10.0
            self.pub.publish(stale)
        if c.episode == 1 and c.frame + 1 == SILENT_FRAME:
            c.frame += 1  # swallow this frame: no answer
            return
        super().on_joint_states(msg)


if __name__ == "__main__":
    sys.exit(run_node("faulty_controller", FaultyNode))
