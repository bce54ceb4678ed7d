"""Identification of the decoupled model (3) from a bag of the coupled 6-DOF vehicle (issue 26).

A bag of the coupled vehicle (``rov simulate`` of a scenario with a ``vehicle:`` file, e.g.
``config/scenarios/bluerov2_identification.yaml``) carries ``/odom`` (the twist ν = [u v w p q
r] in ``base_link_fsd``), ``/cmd_wrench`` (τ_c, six components) and ``/thrusters/thrust`` (the
thrust f each thruster produced, after curve, lag and saturation). Per DOF j of the ones the
laws drive (surge, sway, heave, yaw: the paper's four, by name) the fit of
:mod:`.identifier` takes ν_j and

- ``produced`` (default): τ_j of τ = T f, T (6, n) from the vehicle file's thrusters
  (:func:`rov_sim.vehicle.allocation_matrix`), f at the samples averaged over each interval
  (f is continuous under the thrusters' lag, so its mean over [t_k, t_k+1) is the trapezoid
  (f_k + f_k+1) / 2, to O(T²)); what acted on the vehicle;
- ``commanded``: τ_c,j held, as the paper's experiment records its thrust. The T200's lag
  (0.1 s) then looks like added mass: the fit's m comes out about 20 % heavy.

The truth it is compared with is the vehicle's own diagonal terms
(:func:`rov_control.batch.vehicle_scenario.diagonal_model`: (M_RB + M_A)_jj, d_Q,j, d_L,j,
b_heave = -(W - B)), of the vehicle file stored in the bag's scenario or given.

:func:`parameter_errors` puts the four parameters on one scale, the share of the DOF's drag at
its rms speed v̄ in the data, D̄ = d_Q v̄² + d_L v̄ (truth), so that a term whose true value is
zero (sway's d_L) has an error too: e_m = |Δm| / m and e_dQ = |Δd_Q| / d_Q (relative), e_dL =
|Δd_L| v̄ / D̄ and e_b = |Δb| / D̄ (the force the error makes at v̄, against the drag there).
:func:`coupling_share` says how close a decoupled fit can be expected to come: the share of
each DOF's wrench that the true diagonal model leaves unexplained on the same data.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
from typing import Any, Literal, Mapping, Sequence

import numpy as np
import yaml

from rov_control.analysis.identification.experiment import IdentificationData
from rov_control.analysis.identification.identifier import IdentificationError
from rov_control.batch.vehicle_scenario import diagonal_model, is_vehicle_document
from rov_sim.params import DOF_NAMES
from rov_sim.vehicle import (allocation_matrix, body_arrays, DOF_NAMES_6, load_vehicle,
                             Vehicle)

IDENTIFIED_DOFS: tuple[str, ...] = DOF_NAMES
"""The DOFs the laws drive on the coupled vehicle and identification fits: surge, sway, heave,
yaw (roll and pitch are held by PD)."""
IDENTIFIED_COLUMNS: tuple[int, ...] = tuple(DOF_NAMES_6.index(n) for n in IDENTIFIED_DOFS)
"""Their columns in the vehicle's ν = [u v w p q r]: (0, 1, 2, 5)."""
WRENCHES = ('produced', 'commanded')
THRUST_TOPIC = 'thrusters/thrust'
ERROR_NAMES = ('e_m', 'e_dQ', 'e_dL', 'e_b')


@dataclass(frozen=True)
class VehicleIdentificationData:
    """The samples of :class:`IdentificationData` (``truth``: the vehicle's diagonal terms of
    the identified DOFs) and where they came from."""

    data: IdentificationData
    vehicle: Vehicle
    wrench: str


def bag_vehicle_file(metadata: Mapping[str, Mapping[str, str]]) -> Path | None:
    """The vehicle file of the scenario stored in a bag (``rov simulate`` writes its absolute
    path), or None when the bag is not one of the coupled vehicle."""
    text = (metadata.get('scenario') or {}).get('yaml')
    if not text:
        return None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError:
        return None
    if not is_vehicle_document(doc) or not isinstance(doc['vehicle'], str):
        return None
    return Path(doc['vehicle'])


def is_vehicle_bag(path: str | os.PathLike[str]) -> bool:
    """The bag at ``path`` is one of the coupled vehicle (its stored scenario names a vehicle
    file); False when it cannot be read (the reader then says why)."""
    from rov_control.bag.reader import BagReader

    try:
        with BagReader(Path(path)) as reader:
            return bag_vehicle_file(dict(reader.metadata)) is not None
    except (OSError, ValueError):
        return False


def read_vehicle_bag(path: str | os.PathLike[str], *,
                     wrench: Literal['produced', 'commanded'] = 'produced',
                     vehicle_file: str | os.PathLike[str] | None = None,
                     namespace: str | None = None) -> VehicleIdentificationData:
    """The twist and wrench of the identified DOFs in a bag of the coupled vehicle, aligned on
    the odometry stamps (a command or a thrust held until the next: the latest at or before
    each sample); the truth from ``vehicle_file``, default the bag's own.

    Raises IdentificationError (naming the bag) when a topic is missing or the odometry is not
    uniformly sampled, ConfigError when the vehicle file is bad.
    """
    from rov_control.analysis.evaluation.loading import held_values
    from rov_control.bag.errors import BagFormatError
    from rov_control.bag.names import resolve_topics
    from rov_control.bag.reader import BagReader
    from rov_control.codec.columns import JointStateArrays, OdometryArrays, WrenchArrays

    if wrench not in WRENCHES:
        raise IdentificationError(f'wrench must be one of {list(WRENCHES)}, got {wrench!r}')
    path = Path(path)
    with BagReader(path) as reader:
        if reader.problem:
            raise BagFormatError(f'{reader.path}: damaged bag ({reader.problem}); '
                                 f'`rov bag recover {path}` rebuilds what it can')
        metadata = dict(reader.metadata)
        source = vehicle_file if vehicle_file is not None else bag_vehicle_file(metadata)
        if source is None:
            raise IdentificationError(f'{path}: not a bag of the coupled vehicle (its scenario '
                                      'names no vehicle file); give --vehicle-file')
        second = THRUST_TOPIC if wrench == 'produced' else 'cmd_wrench'
        found = resolve_topics(list(reader.topics), {'odom': 'odom', 'wrench': second},
                               [('odom', 'wrench')], namespace=namespace, bag=str(path))
        for topic in found.names.values():
            info = reader.topics.get(topic)
            if info is None or info.count == 0:
                raise IdentificationError(f'{path}: needs topic {topic} with messages')
        _, od = reader.read_topic_arrays(found['odom'])
        _, wr = reader.read_topic_arrays(found['wrench'])
    vehicle = load_vehicle(Path(source))
    assert isinstance(od, OdometryArrays)
    if isinstance(wr, JointStateArrays):
        stored = [str(n) for n in wr.name[0]] if wr.name.size else []
        if sorted(stored) != sorted(vehicle.thruster_names):
            raise IdentificationError(f'{path}: {found["wrench"]} names {stored}, not the '
                                      f'thrusters of {source}')
        f = wr.effort[:, [stored.index(n) for n in vehicle.thruster_names]]
        f_mid = np.vstack([0.5 * (f[:-1] + f[1:]), f[-1:]])    # interval means, trapezoid
        tau6 = f_mid @ allocation_matrix(vehicle.positions, vehicle.directions).T
    else:
        assert isinstance(wr, WrenchArrays)
        tau6 = np.hstack([wr.force, wr.torque])
    nu = np.hstack([od.linear, od.angular])
    cols = list(IDENTIFIED_COLUMNS)
    order_ns = np.argsort(wr.stamp_ns, kind='stable')
    tau = held_values(od.stamp_ns, wr.stamp_ns[order_ns], tau6[order_ns][:, cols])
    keep = np.isfinite(tau).all(axis=1)
    stamp, v, tau = od.stamp_ns[keep], nu[keep][:, cols], tau[keep]
    if stamp.size < 10:
        raise IdentificationError(f'{path}: {stamp.size} odometry samples with a wrench; '
                                  'need >= 10')
    steps = np.diff(stamp)
    period_ns = float(np.median(steps))
    if period_ns <= 0 or np.abs(steps - period_ns).max() > 0.01 * period_ns:
        raise IdentificationError(f'{path}: odometry is not uniformly sampled')
    truth = diagonal_model(body_arrays(vehicle))[cols]
    data = IdentificationData((stamp - stamp[0]) / 1e9, tau, v, period_ns / 1e9,
                              IDENTIFIED_DOFS, truth)
    return VehicleIdentificationData(data, vehicle, wrench)


def parameter_errors(psi: np.ndarray, truth: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(D, 4) [e_m, e_dQ, e_dL, e_b] of the module docstring: identified ``psi`` (D, 4) [m,
    d_Q, d_L, b] against ``truth`` (D, 4), on the scale of the drag at the rms speed of the
    measured velocity ``v`` (N, D) [m/s | rad/s]. NaN parameters give an infinite error."""
    psi = np.asarray(psi, dtype=float)
    truth = np.asarray(truth, dtype=float)
    speed = np.sqrt(np.mean(np.asarray(v, dtype=float) ** 2, axis=0))
    drag = truth[:, 1] * speed ** 2 + truth[:, 2] * speed
    delta = np.abs(psi - truth)
    errors = np.stack([delta[:, 0] / truth[:, 0], delta[:, 1] / truth[:, 1],
                       delta[:, 2] * speed / drag, delta[:, 3] / drag], axis=-1)
    return np.where(np.isfinite(errors), errors, np.inf)


def coupling_share(data: IdentificationData) -> np.ndarray:
    """(D,) the share of the wrench that the truth's decoupled model (3) leaves unexplained:
    rms(τ_k - m (v_k+1 - v_k) / T - d_Q g̅_k - d_L v̅_k - b) / rms(τ) over the intervals (g =
    v|v| and v averaged over each by the trapezoid, as the fits integrate them). The
    couplings the decoupled model lacks (Coriolis, the restoring moments off level, the other
    DOFs' pull) make it; a fit of the decoupled model cannot be much closer to the truth than
    this share of each DOF's wrench."""
    assert data.truth is not None
    v, tau, m = data.v, data.tau, data.truth
    g = v * np.abs(v)
    model = (m[:, 0] * np.diff(v, axis=0) / data.period + m[:, 1] * 0.5 * (g[:-1] + g[1:])
             + m[:, 2] * 0.5 * (v[:-1] + v[1:]) + m[:, 3])
    rms_tau = np.sqrt(np.mean(tau ** 2, axis=0))
    return np.asarray(np.sqrt(np.mean((tau[:-1] - model) ** 2, axis=0))
                      / np.where(rms_tau > 0, rms_tau, np.inf))


def error_rows(psi: np.ndarray, data: IdentificationData, tolerance: float | None = None
               ) -> list[dict[str, Any]]:
    """Per DOF: the errors by name and, with a ``tolerance``, whether all are within it."""
    assert data.truth is not None
    errors = parameter_errors(psi, data.truth, data.v)
    share = coupling_share(data)
    rows: list[dict[str, Any]] = []
    for j, name in enumerate(data.dof_names):
        row: dict[str, Any] = {'dof': name, **dict(zip(ERROR_NAMES, map(float, errors[j]))),
                               'coupling_share': float(share[j])}
        if tolerance is not None:
            row['pass'] = bool(np.all(errors[j] <= tolerance))
        rows.append(row)
    return rows


def format_errors(method: str, psi: np.ndarray, data: IdentificationData,
                  tolerance: float | None, names: Sequence[str] = ERROR_NAMES) -> str:
    """The errors of one method as a table, with PASS/FAIL per DOF when given a tolerance."""
    head = f'{"vs vehicle":<11}' + ''.join(f'{n:>9}' for n in names) + f'{"coupling":>10}'
    lines = [f"{method}: identified against the vehicle's diagonal terms", head]
    for row in error_rows(psi, data, tolerance):
        line = (f'{row["dof"]:<11}' + ''.join(f'{row[n]:>9.2%}' for n in names)
                + f'{row["coupling_share"]:>10.1%}')
        if 'pass' in row:
            line += f'  {"PASS" if row["pass"] else "FAIL"} (<= {tolerance:.0%})'
        lines.append(line)
    return '\n'.join(lines)
