"""A run's parameter files: the shipped rig files a rig run adds, the bridge's share of the
plant's experiment, and the launcher's override file (plan.py writes one per run)."""

from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import yaml

from ..core.config import BRIDGE_NODE, EMULATOR_SECTION, FIRMWARE_SECTION
from ..core.parameters import load_parameter_files
from ..rig import require_command_entry
from ..studies.paper import PathLike, params_dir


def rig_param_files(rig: str, paths: Sequence[PathLike]) -> List[str]:
    """The user's parameter files, with the shipped rig files added where a rig run needs sections
    they lack (hardware_bridge; rig_emulator for the emulator, rig_firmware for the firmware on
    simavr)."""
    files = [str(p) for p in paths]
    sections = set(load_parameter_files(files).values)
    if rig != 'simulator' and BRIDGE_NODE not in sections:
        files.append(str(params_dir() / 'rig.yaml'))
    if rig == 'emulator' and EMULATOR_SECTION not in sections:
        files.append(str(params_dir() / 'rig_emulator.yaml'))
    if rig == 'firmware' and FIRMWARE_SECTION not in sections:
        files.append(str(params_dir() / 'rig_firmware.yaml'))
    return files


def bridge_overrides(
    plant: Dict[str, Any], duration: float, port: Optional[str]
) -> Dict[str, Any]:
    """The bridge runs the experiment the plant simulator would: its duration and disturbance."""
    require_command_entry(plant, '--disturbance-entry')
    out = {
        k: plant[k]
        for k in (
            'disturbance.kind',
            'disturbance.amplitude',
            'disturbance.time',
            'disturbance.frequency',
        )
    }
    out.update({'duration': duration, 'autostart': False})
    if port is not None:
        out['port'] = port
    return out


class _PlainDumper(yaml.SafeDumper):
    """YAML without anchors and aliases: rcl's parameter-file parser refuses them."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def override_file(directory: Path, overrides: Dict[str, Dict[str, Any]]) -> Path:
    """The run's launcher_overrides.yaml, the last parameter file its nodes read."""
    path = directory / 'launcher_overrides.yaml'
    doc = {node: {'ros__parameters': values} for node, values in overrides.items() if values}
    path.write_text(yaml.dump(doc, Dumper=_PlainDumper, default_flow_style=None), encoding='utf-8')
    return path
