"""Pre-flight check of a node's ROS parameter file, without starting the node (for ``rov run``).

A parameter file is loaded with the safe loader (:mod:`rov_control.core.yaml_io`: no aliases, size
limited) and must be a mapping ``<node pattern>: {ros__parameters: {...}}``; nested mappings
give dotted names. Values must be ROS parameter values (a scalar, or a list of one scalar type)
of the type the node declares (a YAML ``300`` for a double is refused, as rclpy refuses it);
then the node's own parser validates the whole configuration (defaults + the file). Errors are
:class:`~rov_sim.config_values.ConfigError` naming the file and the key, so that ``rov run`` ends
with one line and status 2 before any process is started, instead of a node dying later. A
controller file that names a ``vehicle_file`` is checked as the coupled vehicle's controller
(its six DOFs, ``allocation`` and ``failed_thrusters``: :mod:`rov_control.ros.vehicle_params`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from rov_control.core.yaml_io import load_yaml_file
from rov_sim.params import DOF_NAMES
from rov_sim.vehicle import DOF_NAMES_6
from rov_sim.config_values import ConfigError

_SCALARS = (bool, int, float, str)


def _flatten(tree: Mapping[Any, Any], prefix: str, out: dict[str, Any]) -> None:
    for key, value in tree.items():
        if not isinstance(key, str) or not key:
            raise ConfigError(f'{prefix}{key!r}', 'parameter names must be non-empty strings')
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            if not value:
                raise ConfigError(name, 'an empty mapping is not a parameter value')
            _flatten(value, f'{name}.', out)
        else:
            out[name] = value


def _kind(value: Any) -> type | None:
    for kind in _SCALARS:            # bool before int: True is an int in Python
        if type(value) is kind:
            return kind
    return None


def _applies(pattern: str, node: str | None) -> bool:
    """Whether a parameter-file node key (``/**/plant``, ``/ns/plant``, ``/**``) names ``node``."""
    last = pattern.rstrip('/').rsplit('/', 1)[-1]
    return node is None or last in (node, '*', '**')


def read_parameter_file(path: str | Path, node: str | None = None) -> dict[str, Any]:
    """Flat ``{name: value}`` of the ros__parameters blocks in the file that apply to ``node``
    (all if None; later blocks win)."""
    doc = load_yaml_file(path)
    if not isinstance(doc, Mapping) or not doc:
        raise ConfigError('<root>', 'must be a mapping of node names to {ros__parameters: ...}')
    values: dict[str, Any] = {}
    for pattern, block in doc.items():
        if not isinstance(pattern, str) or not isinstance(block, Mapping) or set(block) != {
                'ros__parameters'}:
            raise ConfigError(str(pattern), 'must be a mapping with the single key '
                              'ros__parameters')
        if not _applies(pattern, node):
            continue
        params = block['ros__parameters']
        if not isinstance(params, Mapping):
            raise ConfigError(f'{pattern}.ros__parameters', 'must be a mapping of parameters')
        _flatten(params, '', values)
    for name, value in values.items():
        if isinstance(value, list):
            kinds = {_kind(v) for v in value}
            if None in kinds or len(kinds) > 1:
                raise ConfigError(name, 'a list parameter needs values of one scalar type '
                                  f'(got {value!r:.60})')
        elif _kind(value) is None:
            raise ConfigError(name, f'is not a parameter value (got {value!r:.60})')
    return values


NodeParts = tuple[Callable[..., list[Any]], Callable[[Mapping[str, Any], Sequence[str]], Any],
                  bool]


def _with_options(module: Any, options: Any) -> NodeParts:
    """The node's specs and parser extended by its option rows (declared alongside)."""
    from rov_control.ros.params import Spec

    def specs(names_or_count: Any) -> list[Any]:
        n = names_or_count if isinstance(names_or_count, int) else len(names_or_count)
        return module.parameter_specs(names_or_count) + [
            Spec(*row) for row in options.parameter_rows(n)]

    def parse(values: Mapping[str, Any], names: Sequence[str]) -> Any:
        config = module.parse_config(values, names)
        options.parse_node_options(values, len(names))
        return config
    return specs, parse, False


def _node_parts(node: str) -> NodeParts:
    """(parameter_specs, parse_config, specs take the names (not their count)), options
    (:mod:`rov_sim.plant_options`, :mod:`rov_control.ros.controller_options`) included."""
    if node == 'plant':
        from rov_control.ros import plant_node
        from rov_sim import plant_options
        return _with_options(plant_node, plant_options)
    if node == 'controller':
        from rov_control.ros import controller_node, controller_options
        specs, parse, _ = _with_options(controller_node, controller_options)
        return specs, parse, True
    if node == 'reference':
        from rov_control.ros import reference_node
        return reference_node.parameter_specs, reference_node.parse_config, False
    if node == 'autopilot':     # no DOFs: the bridge maps the wrench of all four
        from rov_control.ros import autopilot_node
        return (lambda _: autopilot_node.parameter_specs(),
                lambda values, _: autopilot_node.parse_config(values), False)
    raise ValueError(f'no parameter check for node {node!r}')


def check_parameter_file(node: str, path: str | Path,
                         overrides: Mapping[str, Any] | None = None) -> None:
    """Raise ConfigError (message starting with the path) unless ``path`` configures ``node``
    (``plant``, ``controller``, ``reference`` or ``autopilot``) validly; ``overrides`` as given
    on the command line win over the file."""
    try:
        values = read_parameter_file(path, node)
        vehicle_file = str({**values, **(overrides or {})}.get('vehicle_file', ''))
        vehicle = node == 'controller' and bool(vehicle_file)
        all_names = list(DOF_NAMES_6 if vehicle else DOF_NAMES)
        names = values.get('dof_names', all_names)
        values.pop('dof_names', None)
        if vehicle and names != all_names:
            raise ConfigError('dof_names', f'the vehicle of vehicle_file has the DOFs '
                              f'{all_names} (got {names!r:.60})')
        if not isinstance(names, list) or not names or any(
                not isinstance(n, str) or n not in all_names for n in names) or len(
                set(names)) != len(names):
            raise ConfigError('dof_names', f'must be distinct names drawn from '
                              f'{all_names} (got {names!r:.60})')
        specs_of, parse, by_names = _node_parts(node)
        specs = specs_of(names if by_names else len(names))
        if node == 'controller':     # the coupled vehicle's (rov_control.ros.vehicle_params)
            from rov_control.ros import vehicle_params as vparams
            specs += [vparams.VEHICLE_FILE] + (vparams.controller_specs() if vehicle else [])
        merged: dict[str, Any] = {}
        for spec in specs:
            default = spec.default
            merged[spec.name] = list(default) if isinstance(default, tuple) else default
            if spec.name not in values:
                continue
            value = values[spec.name]
            expected = spec.element or (type(default[0]) if isinstance(default, (list, tuple))
                                        and default else type(default))
            if isinstance(default, (list, tuple)):
                if not isinstance(value, list) or any(type(v) is not expected for v in value):
                    raise ConfigError(spec.name, f'must be a list of {expected.__name__} '
                                      f'(got {value!r:.60})')
            elif type(value) is not expected:
                raise ConfigError(spec.name, f'must be a {expected.__name__} (got '
                                  f'{value!r:.60})')
            merged[spec.name] = value
        unknown = sorted(set(values) - set(merged) - {'use_sim_time'})
        unknown = [n for n in unknown if not n.startswith('qos_overrides.')]
        if unknown:                          # ROS would ignore it silently: a typo
            raise ConfigError(unknown[0], f'not a parameter of the {node} node')
        parse(merged, names)                 # the file alone, then as rov run overrides it
        if overrides:
            parse({**merged, **overrides}, names)
        if vehicle:
            from rov_control.ros import vehicle_params as vparams
            found = vparams.vehicle_from_parameter(vehicle_file)
            if found is not None:
                vparams.parse_allocation({**merged, **(overrides or {})}, found)
    except ConfigError as error:
        text = str(error)
        raise ConfigError(str(path), text[len(str(path)) + 2:] if text.startswith(
            str(path)) else text) from None
