"""The cells of the study, and the one way to name what is made for a cell.

A cell is what the paper's Tab. 1 indexes, plus the plant: a sensor (what the controller's z
comes from: ``true`` the exact fixation depth, ``depth`` or ``rgb`` a CNN on that camera), a
fixation height l0 [m], and the pole model the sim runs (``point_mass``, the paper's theory and
our default, or ``uniform_rod``, what the paper's PyBullet ran; cartpole_sim/plant/model.py).

Every file made for a cell is named from ``cell_name``: ``<sensor>_l0_<l0:.2f>`` for the point
mass, with ``_rod`` appended for the uniform rod, so a point-mass cell never picks up a rod
file by name:

  bags/sysid/<cell>/                                   scripts/collect_sysid.py
  cartpole_control/controllers/hinf_<method>_<cell>.json   scripts/synthesize.py
  cartpole_control/policies/sac_<cell>.zip             scripts/train_sac.py
    (another recipe's: sac_<sensor>_l0_<l0><recipe>[_rod].zip, SAC_RECIPES)
  cartpole_perception/models/<sensor>_l0_<l0:.2f>.pt   scripts/train_perception.py

The CNNs are named without the plant: the rod and the point mass have the same geometry
(only the pole's inertial block differs, cartpole_sim/plant/urdf.py), so a camera image maps to the
same z on both plants and one model serves both.
"""
from __future__ import annotations

import argparse
import re

from cartpole_sim.plant.model import POLE_MODELS

FIXATIONS = (1.0, 0.9, 0.8, 0.7)  # the paper's l0 [m] (Tab. 1)
SENSORS = ("true", "depth", "rgb")
CONTROLLERS = ("hinf", "sac")  # the study's two controllers (the graph also runs zero, lqr, excitation)
# what a sweep cell may run: the two, and the MPC and gain-scheduled LQ of issue 35
SWEEP_CONTROLLERS = CONTROLLERS + ("mpc", "scheduled")
METHODS = ("fullstate", "arxhk", "n4sid")  # H-infinity's identification methods (Appendix E)
DEFAULT_POLE_MODEL = "point_mass"
# SAC recipes a sweep can run, and the suffix scripts/train_sac.py gives their policies: the
# shipped one (README, SAC), and the paper's (Appendix F: the z history alone, raw, critics on
# the same observation: --critic z --actor-input raw --forces 0)
SAC_RECIPES = {"shipped": "", "paper": "_critic-z_raw_u0"}
PLANT_SUFFIX = {"point_mass": "", "uniform_rod": "_rod"}
PLANT_LABEL = {"point_mass": "point mass", "uniform_rod": "uniform rod"}
assert set(PLANT_SUFFIX) == set(POLE_MODELS)

_NAME = re.compile(r"^(?P<sensor>[a-z]+)_l0_(?P<l0>\d+\.\d\d)(?P<rod>_rod)?$")


def check_pole_model(pole_model: str) -> str:
    if pole_model not in POLE_MODELS:
        raise ValueError(f"pole model must be one of {POLE_MODELS}, got {pole_model!r}")
    return pole_model


def cell_name(sensor: str, fixation_m: float, pole_model: str = DEFAULT_POLE_MODEL) -> str:
    """'<sensor>_l0_<l0:.2f>' (point mass) or '<sensor>_l0_<l0:.2f>_rod' (uniform rod)."""
    return f"{sensor}_l0_{float(fixation_m):.2f}{PLANT_SUFFIX[check_pole_model(pole_model)]}"


def sensor_l0_arg(text: str) -> tuple[str, float]:
    """(sensor, l0) of a script's SENSOR:L0 argument ('true:0.8'); argparse's error otherwise."""
    sensor, _, l0 = text.partition(":")
    if sensor not in SENSORS or not l0:
        raise argparse.ArgumentTypeError(f"a cell is <sensor>:<l0> with sensor in {SENSORS}, got {text!r}")
    try:
        return sensor, float(l0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"l0 of {text!r} is not a number") from None


def parse_cell_name(name: str) -> tuple[str, float, str]:
    """(sensor, l0, pole model) of a name made by cell_name; ValueError otherwise."""
    m = _NAME.match(name)
    if not m:
        raise ValueError(f"{name!r} is not a cell name (<sensor>_l0_<l0>[_rod])")
    return m["sensor"], float(m["l0"]), "uniform_rod" if m["rod"] else "point_mass"


def hinf_file(method: str, sensor: str, fixation_m: float, pole_model: str = DEFAULT_POLE_MODEL) -> str:
    """File name of a shipped H-infinity controller."""
    return f"hinf_{method}_{cell_name(sensor, fixation_m, pole_model)}.json"


def mpc_file(sensor: str, fixation_m: float, pole_model: str = DEFAULT_POLE_MODEL) -> str:
    """File name of a shipped MPC controller (cartpole_control/synthesis/mpc.py)."""
    return f"mpc_{cell_name(sensor, fixation_m, pole_model)}.json"


def sac_file(sensor: str, fixation_m: float, pole_model: str = DEFAULT_POLE_MODEL, recipe: str = "shipped") -> str:
    """File name of a SAC policy: the shipped recipe's, or another recipe's (SAC_RECIPES; its
    suffix before the plant's, as scripts/train_sac.py names the run: sac_<sensor>_l0_<l0><recipe>[_rod])."""
    if recipe not in SAC_RECIPES:
        raise ValueError(f"SAC recipe must be one of {tuple(SAC_RECIPES)}, got {recipe!r}")
    return f"sac_{sensor}_l0_{float(fixation_m):.2f}{SAC_RECIPES[recipe]}{PLANT_SUFFIX[check_pole_model(pole_model)]}.zip"


def recorded_pole_model(record: dict) -> str:
    """The pole model a controller's or policy's metadata names (files made before the rod
    existed name none: they are point-mass ones)."""
    return record.get("pole_model", DEFAULT_POLE_MODEL)


def add_cell_arguments(parser, fixations=(1.0,), sensors=("true",)) -> None:
    """The scripts' --fixations l0 [m] and --sensors options (an argparse parser)."""
    parser.add_argument("--fixations", type=float, nargs="+", default=list(fixations), help="l0 [m]")
    parser.add_argument("--sensors", nargs="+", choices=SENSORS, default=list(sensors))


def check_same_plant(record: dict, pole_model: str, path: str) -> None:
    """Raise ValueError if the metadata of the file at `path` was made for another plant."""
    made_for = recorded_pole_model(record)
    if made_for != pole_model:
        raise ValueError(f"{path} was made for the {made_for} pole, not for this cell's {pole_model}; "
                         f"pick the file of this plant (pole_model:={made_for} to run that one)")
