"""ROS parameter files for the controller and plant nodes, written with a comment per value.

The one writer of ``controller.yaml`` (``rov identify --write-params`` and ``rov tune``) and of
``plant.yaml`` (``rov identify --write-params``). The files have the layout of the shipped
config/controller.yaml and config/jhu_rov.yaml::

    /**/controller:
      ros__parameters:
        # where the value comes from
        kp: [266.3, 424.6, 1603.3, 98.04]
        model:
          # ...
          mass: [...]

Floats are written as the shortest decimal that reads back to the same double (``repr``),
always with a '.' so that rcl's parser types them as doubles (a YAML ``300`` is an integer
there, refused for a double parameter). Both the project's loader
(:func:`rov_control.ros.param_files.read_parameter_file`) and rcl's (``--params-file``) read
them to the numbers given.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import textwrap
from typing import Mapping, Sequence

import numpy as np

from rov_sim.params import PARAM_NAMES, PlantParameters

WIDTH = 99
ParameterValue = str | float | Sequence[float] | Sequence[str]


@dataclass(frozen=True)
class Entry:
    """One parameter: dotted ``name`` (``model.mass``), value, and where it comes from."""

    name: str
    value: ParameterValue
    comment: str = ''


def format_float(value: float) -> str:
    """``repr`` of a finite float, with a '.' in the mantissa (1e-05 -> 1.0e-05)."""
    number = float(value)
    if not np.isfinite(number):
        raise ValueError(f'parameter values must be finite (got {number})')
    text = repr(number)
    mantissa, e, exponent = text.partition('e')
    if '.' not in mantissa:
        mantissa += '.0'
    return mantissa + e + exponent


def format_value(value: ParameterValue) -> str:
    if isinstance(value, str):
        return f"'{value}'" if not value or not value.replace('_', '').isalnum() else value
    if isinstance(value, (float, int, np.floating)):
        return format_float(float(value))
    items = list(value)
    if items and all(isinstance(v, str) for v in items):
        return '[' + ', '.join(format_value(str(v)) for v in items) + ']'
    return '[' + ', '.join(format_float(float(v)) for v in items) + ']'   # type: ignore[arg-type]


def _comment_lines(text: str, indent: str) -> list[str]:
    if not text:
        return []
    return [f'{indent}# {line}' for line in textwrap.wrap(
        text, WIDTH - len(indent) - 2, break_on_hyphens=False, break_long_words=False)]


def parameter_file_text(node: str, entries: Sequence[Entry], header: Sequence[str] = ()
                        ) -> str:
    """The parameter file of ``node`` (``/**/node: ros__parameters:``), ``header`` as comment
    lines at the top, each entry under its comment; dotted names nest as mappings."""
    lines = [line for text in header for line in (_comment_lines(text, '') or ['#'])]
    lines += [f'/**/{node}:', '  ros__parameters:']
    opened: list[str] = []
    for entry in entries:
        *sections, leaf = entry.name.split('.')
        common = 0
        while (common < min(len(opened), len(sections))
               and opened[common] == sections[common]):
            common += 1
        opened = opened[:common]
        for section in sections[common:]:
            lines.append('    ' + '  ' * len(opened) + f'{section}:')
            opened.append(section)
        indent = '    ' + '  ' * len(opened)
        lines += _comment_lines(entry.comment, indent)
        lines.append(f'{indent}{leaf}: {format_value(entry.value)}')
    return '\n'.join(lines) + '\n'


def write_text(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def controller_entries(dof_names: Sequence[str], law: str, gains: Mapping[str, np.ndarray],
                       model: np.ndarray, psi_hat0: np.ndarray,
                       comments: Mapping[str, str]) -> list[Entry]:
    """The controller node's ``dof_names``, ``law``, gains (``kp``, ``kd``, ``ki``,
    ``epsilon`` (D,), ``gamma`` (D, 4)), ``model`` and ``psi_hat0`` (D, 4) in the order of Psi;
    ``comments`` by dotted name (``gamma.mass``, ``model.buoyancy``, ...; a section name such
    as ``model`` comments each of its values that has none of its own)."""
    def comment(name: str) -> str:
        return comments.get(name, comments.get(name.split('.')[0], ''))

    out = [Entry('dof_names', list(dof_names), comment('dof_names')),
           Entry('law', law, comment('law'))]
    for name in ('kp', 'kd', 'ki', 'epsilon'):
        out.append(Entry(name, [float(v) for v in gains[name]], comment(name)))
    for section, table in (('gamma', gains['gamma']), ('model', model), ('psi_hat0', psi_hat0)):
        for p, param in enumerate(PARAM_NAMES):
            name = f'{section}.{param}'
            out.append(Entry(name, [float(v) for v in np.asarray(table)[:, p]], comment(name)))
    return out


def plant_entries(plant: PlantParameters, comments: Mapping[str, str]) -> list[Entry]:
    """The plant node's ``dof_names`` and model (mass, quadratic_drag, linear_drag,
    buoyancy), as in config/jhu_rov.yaml; ``comments`` by name."""
    out = [Entry('dof_names', list(plant.dof_names), comments.get('dof_names', ''))]
    for name, column in zip(PARAM_NAMES, plant.psi_columns()):
        out.append(Entry(name, [float(v) for v in column], comments.get(name, '')))
    return out
