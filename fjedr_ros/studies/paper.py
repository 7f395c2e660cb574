"""The paper's study, shared by the commands: its scenarios, the shipped parameter files, the
disturbance options, and the experiment on the numerical core (fjedr-sim's library). The
controllers are the registered ones (core/controllers/plugin.py) that the files give a section.
"""

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..recording.packages import ament_share
from ..core.config import PLANT_NODE, ExperimentConfig
from ..core.simulation import SimulationResult, run_experiment
from ..reports.tables import write_table1

SCENARIOS = ('nominal', 'disturbance')
PAPER_STEP_VOLTS = 60.0  # the paper's disturbance, when the parameter files configure none
PathLike = Union[str, Path]
Indexes = Dict[str, List[float]]


@dataclass(frozen=True)
class DisturbanceOptions:
    """The command line's disturbance options; None keeps the parameter files' value."""

    volts: Optional[float] = None  # a step of this amplitude (0: none)
    time: Optional[float] = None
    entry: Optional[str] = None


def params_dir() -> Path:
    """The shipped params/: beside the package in a checkout, in share/fjedr_ros when installed."""
    checkout = Path(__file__).resolve().parents[2]  # fjedr_ros/studies/ -> the checkout
    for candidate in (checkout / 'params', Path(sys.prefix) / 'share' / 'fjedr_ros' / 'params'):
        if (candidate / 'single_link.yaml').is_file():
            return candidate
    raise FileNotFoundError('cannot find the fjedr_ros params/ folder; pass --params FILE')


def default_params() -> List[Path]:
    return [params_dir() / 'single_link.yaml']


def single_link_from_urdf(folder: PathLike, urdf_text: str, joint: str = 'joint1') -> Path:
    """The shipped single-link file with its robot from a URDF (robot.urdf beside it, written
    into folder with the file, robot.yaml): the paper's rig as Pinocchio sees it, drawn by the
    live view. Its path."""
    folder = Path(folder)
    (folder / 'robot.urdf').write_text(urdf_text)
    text = (params_dir() / 'single_link.yaml').read_text().replace('joint1', joint)
    text = text.replace(
        '      model: single_link\n',
        '      model: urdf\n      urdf: robot.urdf\n      gravity: [0.0, 0.0, -9.81]\n',
    )
    # the analytic model's own figures: a URDF robot takes them from its links
    kept = [
        line for line in text.splitlines() if 'link_inertia' not in line and 'link_mgl' not in line
    ]
    params = folder / 'robot.yaml'
    params.write_text('\n'.join(kept) + '\n')
    return params


def dds_profile() -> Path:
    """The shipped Fast DDS profile (params/fastdds_profile.xml says what it changes, and why)."""
    return params_dir() / 'fastdds_profile.xml'


def disturbance_overrides(n: int, options: DisturbanceOptions) -> Dict[str, Any]:
    """Plant parameter overrides from the command-line disturbance options."""
    out: Dict[str, Any] = {}
    if options.volts is not None:
        out['disturbance.kind'] = 'step' if options.volts != 0.0 else 'none'
        out['disturbance.amplitude'] = [float(options.volts)] * n
    if options.time is not None:
        out['disturbance.time'] = [float(options.time)] * n
    if options.entry is not None:
        out['disturbance.entry'] = options.entry
    return out


def scenario_overrides(
    base: ExperimentConfig, scenario: str, options: DisturbanceOptions
) -> Dict[str, Any]:
    """The plant's overrides for a scenario of the paper. Nominal: no disturbance; disturbance:
    the options' step, else the files' disturbance, else the paper's 60 V step."""
    plant = base.nodes[PLANT_NODE]
    if scenario == 'nominal':
        return {'disturbance.kind': 'none'}
    if options.volts is None and plant['disturbance.kind'] == 'none':
        options = DisturbanceOptions(PAPER_STEP_VOLTS, options.time, options.entry)
    over = disturbance_overrides(base.n, options)
    over.setdefault('disturbance.kind', plant['disturbance.kind'])
    return over


def load_config(
    paths: Sequence[PathLike], plant_overrides: Optional[Dict[str, Any]] = None
) -> ExperimentConfig:
    """The files, validated, with the plant's overrides (if any) on top; each file read once."""
    base = ExperimentConfig.from_files(paths, package_share=ament_share)
    return base.with_overrides({PLANT_NODE: plant_overrides}) if plant_overrides else base


def write_csv(path: PathLike, result: SimulationResult, joint_names: Sequence[str]) -> None:
    columns = ['t']
    data = [result.t[:, None]]
    for label, values in (
        ('q_d', result.q_d),
        ('q', result.q),
        ('e', result.e),
        ('u', result.u),
        ('v', result.v),
        ('phi_hat', result.estimate),
    ):
        columns += [f'{label}_{j}' for j in joint_names]
        data.append(values)
    np.savetxt(
        path, np.hstack(data), delimiter=',', header=','.join(columns), comments='', fmt='%.10g'
    )


@dataclass
class Comparison:
    """Table 1's runs: {scenario: {controller: indexes}}, the window and the joint names."""

    results: Dict[str, Dict[str, Indexes]]
    window: Tuple[float, float]
    joint_names: List[str]
    figures: List[Any]  # figures.Figure: each written file and its curves


def compare(
    paths: Sequence[PathLike],
    duration: float,
    options: DisturbanceOptions,
    csv: Optional[PathLike] = None,
    figures: Optional[PathLike] = None,
    controllers: Optional[Sequence[str]] = None,
    reference: str = 'dafc',
) -> Comparison:
    """The controllers without and with the disturbance (Table 1).

    Args:
        csv: a file name; each run goes to <stem>_<controller>_<scenario>.csv beside it.
        figures: a folder for Table 1 (Markdown, CSV) and Figures 4-11.
        controllers: the registered controllers to run (None: every one the files give a
            section, in the registry's order).
        reference: the controller the improvement column is measured against.
    Raises:
        ParameterError: a parameter file or an option is invalid.
    """
    base = load_config(paths)
    kinds = tuple(controllers) if controllers else base.controllers
    for kind in kinds:
        base.controller_params(kind)  # each controller's section, before the first run
    results: Dict[str, Dict[str, Indexes]] = {}
    runs: Dict[str, Dict[str, Dict[str, Any]]] = {}
    window = (0.0, 0.0)
    config = base
    for scenario in SCENARIOS:
        config = base.with_overrides({PLANT_NODE: scenario_overrides(base, scenario, options)})
        results[scenario], runs[scenario] = {}, {}
        for controller in kinds:
            result, indexes, window = run_experiment(config, controller, duration)
            results[scenario][controller] = indexes
            runs[scenario][controller] = vars(result)
            if csv:
                stem = Path(csv)
                write_csv(
                    stem.with_name(f'{stem.stem}_{controller}_{scenario}{stem.suffix or ".csv"}'),
                    result,
                    config.nodes[PLANT_NODE]['joint_names'],
                )
    written: List[Any] = []
    if figures:
        from ..reports.figures import paper_figures

        out = Path(figures)
        plant = config.nodes[PLANT_NODE]
        written = paper_figures(
            runs,
            out,
            plant['u_max'],
            plant['disturbance.time'][0],
            joint_names=plant['joint_names'],
        )
        write_table1(out, results, plant['joint_names'], reference)
    return Comparison(results, window, list(base.nodes[PLANT_NODE]['joint_names']), written)


@dataclass
class SingleRun:
    controller: str
    config: ExperimentConfig
    result: SimulationResult
    indexes: Indexes
    window: Tuple[float, float]


def single(
    paths: Sequence[PathLike],
    controller: str,
    duration: float,
    options: DisturbanceOptions,
    csv: Optional[PathLike] = None,
) -> SingleRun:
    """One run of one controller, with the options' disturbance (if any) over the files'."""
    base = load_config(paths)
    overrides = disturbance_overrides(base.n, options)
    config = base.with_overrides({PLANT_NODE: overrides}) if overrides else base
    result, indexes, window = run_experiment(config, controller, duration)
    if csv:
        write_csv(csv, result, config.nodes[PLANT_NODE]['joint_names'])
    return SingleRun(controller, config, result, indexes, window)
