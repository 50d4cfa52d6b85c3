"""The "before" model of a validation: the nominal robot registered to the training rows.

A user reports how far the nominal robot was from the measurements before calibration; for
held-out points that figure needs the nominal kinematics placed where the device saw the robot.
At identify time the NOMINAL chain is registered rigidly (device pose and target points:
``registration.register_chain``) to the training rows a model predicts (sweep and pose rows
with every reading known, after outlier rejection and stream thinning; points-only sweep rows
and base rows left out: a model cannot predict a point without its angle, and base rows are not
points of the arm). ``report.json`` keeps it (``nominal_registration``) so that ``pincal validate``
needs no training file and no nominal URDF.

Beyond ``MAX_ROWS`` rows the registration is fitted to that many, evenly spread over each
target's rows: its 6 + 3T parameters are as well determined, and a big file's identify does not
pay for it (register_chain takes about 30 µs a row, beside a fixed 20-30 ms).
"""

from __future__ import annotations

import numpy as np

from ..errors import IdentificationError
from ..exports.result_dir import NominalModel
from ..exports.result_keys import result_keys
from ..identification.calibration import Calibration
from ..identification.registration import register_chain
from .heldout import predictable_rows

__all__ = ["MAX_ROWS", "register_nominal", "validation_report"]

#: The most training rows the nominal registration is fitted to.
MAX_ROWS = 500


def register_nominal(cal: Calibration) -> NominalModel:
    """The nominal chain of ``cal.robot`` registered to ``cal.measurements``' predictable rows.

    Raises:
        IdentificationError: no such row for some target, or their points do not fix a rigid motion.
    """
    meas = cal.measurements
    rows = _spread(predictable_rows(meas), meas.target, cal.measurements.n_targets)
    if len(rows) == 0:
        raise IdentificationError("no training row has every reading known (points-only sweeps and base rows "
                                  "only): the nominal model cannot be placed")
    weights = None if meas.sigma is None else 1.0 / meas.sigma[rows] ** 2
    chain = cal.robot.chain()
    reg = register_chain(chain, meas.q[rows], meas.target[rows], meas.points[rows], meas.n_targets, weights)
    rms = float(np.sqrt(np.mean(np.sum(reg.residuals**2, axis=1))))
    return NominalModel(chain, reg.base_in_device, reg.points_in_last, len(rows), rms)


def _spread(rows: np.ndarray, target: np.ndarray, n_targets: int) -> np.ndarray:
    """``rows``, or at most ``MAX_ROWS`` of them evenly spread over each target's rows."""
    if len(rows) <= MAX_ROWS:
        return rows
    share = max(1, MAX_ROWS // n_targets)
    out = []
    for t in range(n_targets):
        mine = rows[target[rows] == t]
        pick = np.unique(np.linspace(0, len(mine) - 1, min(share, len(mine))).round().astype(int))
        out.append(mine[pick])
    return np.sort(np.concatenate(out))


def validation_report(cal: Calibration, cross_validation=None) -> dict:
    """The keys of ``report.json`` that validation reads back (``result_dir.result_keys``: the
    base frame, the nominal registration or why there is none, the prediction check) and, given
    one, the ``cross_validation`` (``CrossValidation``)."""
    try:
        nominal = register_nominal(cal)
    except IdentificationError as exc:
        nominal = str(exc)
    out = result_keys(cal, nominal)
    if cross_validation is not None:
        from .report import cross_validation_dict

        out["cross_validation"] = cross_validation_dict(cross_validation)
    return out
