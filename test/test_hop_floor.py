"""The transport floor of the loop benchmark (cartpole_sim/experiments/hop_floor.py): a real
two-process ping-pong with the graph's executor, QoS and environment, and its arithmetic."""
import pytest

from cartpole_sim.experiments.hop_floor import cell_floor, measure, message


def test_a_step_floor_is_the_sim_output_the_fixation_and_the_force():
    hops = {"point": 0.1, "wrench": 0.2, "joint_states": 0.3, "depth": 0.5, "rgb": 0.7}
    assert cell_floor(hops, "true") == pytest.approx(0.6)
    assert cell_floor(hops, "depth") == pytest.approx(0.8)
    assert cell_floor(hops, "rgb") == pytest.approx(1.0)


def test_messages_have_the_sizes_a_step_sends():
    depth, rgb = message("depth"), message("rgb")
    assert (depth.encoding, rgb.encoding) == ("32FC1", "rgb8")
    assert len(depth.data) == depth.height * depth.width * 4 and len(rgb.data) == rgb.height * rgb.width * 3
    with pytest.raises(ValueError, match="kind must be one of"):
        message("pointcloud")


def test_two_processes_answer_every_trip_within_a_plausible_time():
    hops = measure(kinds=("point", "depth"), trips=50)
    assert set(hops) == {"point", "depth"}
    assert 0.0 < hops["point"] < 20.0  # ms: a hop between two processes on one host
    assert 0.0 < hops["depth"] < 50.0  # an image hop: its round trip minus the answer's point hop
