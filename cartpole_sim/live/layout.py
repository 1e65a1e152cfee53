"""The Foxglove layout the package ships (foxglove_layout.json beside this module): the live
view's and the bags' view, with user scripts that derive z and the perception error from a bag
as the live view derives them live. ``python -m cartpole_sim.live.layout --write-layout``
rewrites the file."""
from __future__ import annotations

import argparse
import json
import os
import sys

from cartpole_sim.runtime import protocol as proto

LAYOUT_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "foxglove_layout.json")
SCRIPT_Z_TRUE = "/foxglove_script/z_true"  # the layout's user scripts (for bags)
SCRIPT_Z_ERROR = "/foxglove_script/z_error"

Z_TRUE_SCRIPT = """\
// z = h + l0 sin(theta) from the joint states, for bags (a live view also serves it as
// /cartpole/live/z_true). l0 is the layout variable l0: set it to the run's fixation height.
import { Input } from "./types";

type GlobalVariables = { l0?: number };
type Output = { header: { stamp: { sec: number; nanosec: number }; frame_id: string };
                point: { x: number; y: number; z: number } };

export const inputs = ["/cartpole/joint_states"];
export const output = "/foxglove_script/z_true";

export default function script(event: Input<"/cartpole/joint_states">,
                               globalVars: GlobalVariables): Output | undefined {
  const m = event.message;
  const i = m.name.indexOf("cart_slider");
  const j = m.name.indexOf("pole_hinge");
  if (i < 0 || j < 0) {
    return undefined;
  }
  const l0 = Number(globalVars?.l0 ?? 1.0);
  return { header: m.header, point: { x: m.position[i] + l0 * Math.sin(m.position[j]), y: 0, z: 0 } };
}
"""

Z_ERROR_SCRIPT = """\
// z-hat - z for each fixation, matched to its frame's joint state by stamp, for bags (a live
// view also serves it as /cartpole/live/z_error). l0: the layout variable l0.
import { Input } from "./types";

type GlobalVariables = { l0?: number };
type Output = { header: { stamp: { sec: number; nanosec: number }; frame_id: string };
                point: { x: number; y: number; z: number } };

export const inputs = ["/cartpole/joint_states", "/cartpole/fixation"];
export const output = "/foxglove_script/z_error";

const zByStamp = new Map<string, number>();

export default function script(event: Input<"/cartpole/joint_states"> | Input<"/cartpole/fixation">,
                               globalVars: GlobalVariables): Output | undefined {
  const stamp = event.message.header.stamp;
  const key = `${stamp.sec}.${stamp.nanosec}`;
  if (event.topic === "/cartpole/joint_states") {
    const m = (event as Input<"/cartpole/joint_states">).message;
    const i = m.name.indexOf("cart_slider");
    const j = m.name.indexOf("pole_hinge");
    if (i >= 0 && j >= 0) {
      const l0 = Number(globalVars?.l0 ?? 1.0);
      zByStamp.set(key, m.position[i] + l0 * Math.sin(m.position[j]));
      if (zByStamp.size > 256) {
        zByStamp.delete(zByStamp.keys().next().value as string);
      }
    }
    return undefined;
  }
  const f = (event as Input<"/cartpole/fixation">).message;
  const z = zByStamp.get(key);
  if (z === undefined) {
    return undefined;
  }
  return { header: f.header, point: { x: f.point.x - z, y: 0, z: 0 } };
}
"""


def build_layout(image_topic: str = proto.DEPTH_TOPIC, l0: float = 1.0) -> str:
    """The shipped Foxglove layout (cartpole_sim/live/foxglove_layout.json), as JSON text.

    Left: the camera image above the episode events. Right: z-hat, z and force; the
    perception error; the raw episode events; the l0 slider the user scripts read."""
    import foxglove.layouts as fl

    z_plot = fl.PlotPanel(title="z-hat, z [m] and force [N]", config=fl.PlotConfig(
        paths=[
            fl.PlotSeries(value=f"{proto.FIXATION_TOPIC}.point.x", label="z-hat (perception)", color="#1f77b4"),
            fl.PlotSeries(value=f"{proto.LIVE_Z_TRUE_CHANNEL}.point.x", label="z true (live view)",
                          color="#2ca02c"),
            fl.PlotSeries(value=f"{SCRIPT_Z_TRUE}.point.x", label="z true (script: bags)", color="#98df8a",
                          line_style="dashed"),
            fl.PlotSeries(value=f"{proto.FORCE_TOPIC}.wrench.force.x", label="force [N]", color="#d62728",
                          y_axis_id="force", line_interpolation="step"),
        ],
        secondary_axes=[fl.PlotSecondaryAxis(id="force", label="force [N]", min=-10.0, max=10.0)],
        y_axis_label="z [m]", show_legend=True, legend_display="top", time_window_mode="automatic"))
    err_plot = fl.PlotPanel(title="perception error z-hat - z [m]", config=fl.PlotConfig(
        paths=[
            fl.PlotSeries(value=f"{proto.LIVE_Z_ERROR_CHANNEL}.point.x", label="z-hat - z (live view)",
                          color="#9467bd"),
            fl.PlotSeries(value=f"{SCRIPT_Z_ERROR}.point.x", label="z-hat - z (script: bags)", color="#c5b0d5",
                          line_style="dashed"),
        ],
        y_axis_label="error [m]", show_legend=True, legend_display="top", time_window_mode="automatic"))
    image = fl.ImagePanel(title="camera", config=fl.ImageConfig(image_mode=fl.ImageModeConfig(
        image_topic=image_topic, color_mode="colormap", color_map="turbo", min_value=1.9, max_value=3.1)))
    log = fl.LogPanel(title="episode events (live view)", config=fl.LogConfig(
        topic_to_render=proto.LIVE_EVENTS_CHANNEL, show_level=True, show_time=True, show_name=False))
    raw = fl.RawMessagesPanel(title="episode events (/cartpole/episode)", config=fl.RawMessagesConfig(
        topic_path=f"{proto.EPISODE_TOPIC}.status[0]", expansion="all"))
    slider = fl.VariableSliderPanel(title="l0 [m] (the scripts' fixation height)", config=fl.VariableSliderConfig(
        global_variable_name="l0", slider_props=fl.VariableSliderProps(min=0.1, max=1.0, step=0.1)))
    layout = fl.Layout(
        variables={"l0": float(l0)},
        user_scripts={"z_true": fl.UserScript(name="z true from joint states", source_code=Z_TRUE_SCRIPT),
                      "z_error": fl.UserScript(name="z-hat - z from joint states", source_code=Z_ERROR_SCRIPT)},
        content=fl.SplitContainer(direction="row", items=[
            fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="column", items=[
                fl.SplitItem(proportion=3, content=image),
                fl.SplitItem(proportion=2, content=log),
            ])),
            fl.SplitItem(proportion=2, content=fl.SplitContainer(direction="column", items=[
                fl.SplitItem(proportion=3, content=z_plot),
                fl.SplitItem(proportion=2, content=err_plot),
                fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="row", items=[
                    fl.SplitItem(proportion=2, content=raw),
                    fl.SplitItem(proportion=1, content=slider),
                ])),
            ])),
        ]))
    return json.dumps(json.loads(layout.to_json()), indent=1) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description="Write the Foxglove layout the package ships (the live view's and the bags' view).")
    ap.add_argument("--write-layout", nargs="?", const=LAYOUT_PATH, default=None, metavar="PATH",
                    help=f"write the layout JSON to PATH (default {LAYOUT_PATH})")
    ap.add_argument("--image", choices=("depth", "rgb"), default="depth", help="the image panel's topic")
    ap.add_argument("--l0", type=float, default=1.0, help="the layout variable l0 the user scripts read")
    a = ap.parse_args(argv)
    if not 0.0 < a.l0 <= 1.0:
        ap.error(f"--l0 must be in (0, 1], got {a.l0}")
    text = build_layout(proto.DEPTH_TOPIC if a.image == "depth" else proto.COLOR_TOPIC, a.l0)
    if a.write_layout is None:
        sys.stdout.write(text)
    else:
        with open(a.write_layout, "w") as f:
            f.write(text)
        print(f"wrote {a.write_layout}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
