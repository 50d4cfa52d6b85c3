"""``--joint-errors auto``'s rule (``pincal.validation.model_choice``): of candidates whose
cross-validated errors are known, the simplest within one standard error of the best is chosen,
a failing one is listed with its reason and never chosen, and the report names the one chosen."""

from __future__ import annotations

import functools
import warnings

import numpy as np

from helpers.validation import rigid_campaign
from pincal.errors import PincalError, PincalWarning
from pincal.pipeline import calibrate
from pincal.robot.joint_errors import AUTO_CANDIDATES, Payload
from pincal.simulation import CampaignPlan
from pincal.validation import model_choice
from pincal.validation.model_choice import choose_joint_errors, model_choice_dict, model_choice_table

PAYLOAD = Payload(2.0)
ROWS = 50  # held-out rows of each stub cross-validation


def _spread(rms: float, se: float) -> np.ndarray:
    """(ROWS,) errors [m] whose squares alternate ``rms² (1 ± δ)``: RMS ``rms`` and delta-method
    standard error ``rms δ / (2 √(ROWS - 1))`` = ``se``."""
    delta = 2 * se * np.sqrt(ROWS - 1) / rms
    return rms * np.sqrt(1 + delta * np.resize([1.0, -1.0], ROWS))


#: Known cross-validated errors by candidate (None: its calibration fails). The best is
#: compliance+harmonics (20 µm ± 1 µm); harmonics (20.8 µm, every row alike: its own se 0) is
#: within one of the best's standard errors, none (22 µm) is not; compliance fails.
KNOWN = {
    "none": np.full(ROWS, 22e-6),
    "compliance": None,
    "harmonics": np.full(ROWS, 20.8e-6),
    "compliance,harmonics": _spread(20e-6, 1e-6),
}


class _Stub:
    """``calibrate_with(terms)``: a real calibration with ``terms`` (the payload where they take one),
    or for a candidate whose ``KNOWN`` errors are None a refusal; ``errors`` what its folds will miss by."""

    def __init__(self, meas, nominal, terms):
        self.terms, self.errors = terms, KNOWN[str(terms)]
        self.run = functools.partial(calibrate, robot=nominal, joint_errors=terms,
                                     payload=PAYLOAD if terms.compliance else None)

    def __call__(self, meas):
        if self.errors is None:
            raise PincalError("the payload's torques are singular here (stub)")
        return self.run(meas)


def test_the_simplest_within_one_standard_error_of_the_best_is_chosen(monkeypatch):
    nominal, campaign = rigid_campaign("ur5", CampaignPlan(no_sweep=tuple(range(6)), poses=40, base="none",
                                                           noise=2e-5, lock=(0.3,) * 6))
    meas = campaign.measurements
    calls = []

    def known_cv(meas_, calibrate_, k, main, seed):
        calls.append((k, seed, main.joint_errors is None))
        return type("StubCV", (), {"errors": calibrate_.errors})()

    monkeypatch.setattr(model_choice, "cross_validate", known_cv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PincalWarning)
        choice = choose_joint_errors(meas, functools.partial(_Stub, meas, nominal), 5, seed=7)

    names = [str(c.terms) for c in choice.candidates]
    assert names == [str(t) for t in AUTO_CANDIDATES] == list(KNOWN)
    assert calls == [(5, 7, True), (5, 7, False), (5, 7, False)]  # the same folds for each, the failed one skipped
    for c in choice.candidates:
        errors = KNOWN[str(c.terms)]
        if errors is None:
            continue
        assert np.isclose(c.rms, np.sqrt(np.mean(errors**2)), rtol=1e-12)
        assert np.isclose(c.se, np.std(errors**2, ddof=1) / (2 * c.rms * np.sqrt(ROWS)), rtol=1e-9, atol=1e-15)
    best = choice.candidates[3]
    assert np.isclose(best.se, 1e-6) and choice.candidates[2].se < 1e-15  # harmonics: every row alike
    # Parameters: the real calibrations' free ones, each term adding columns.
    free = [c.parameters for c in choice.candidates]
    assert free[1] == 0 and free[0] < free[2] < free[3]

    failed = choice.candidates[1]
    assert failed.failed == "the payload's torques are singular here (stub)"
    assert np.isnan(failed.rms) and failed.main is None and failed.cross_validation is None
    assert choice.chosen == 2 and choice.best is choice.candidates[2] and choice.folds == 5

    report = model_choice_dict(choice)
    assert report["chosen"] == "harmonics"
    assert report["candidates"][1] == {"terms": "compliance", "parameters": 0, "cv_rms_m": None,
                                       "cv_rms_se_m": None, "failed": failed.failed}
    assert [c.get("failed") for c in report["candidates"]] == [None, failed.failed, None, None]
    table = model_choice_table(choice).splitlines()
    assert "5-fold" in table[0]
    rows = {line.split()[0]: line for line in table[2:]}
    assert [name for name, line in rows.items() if line.endswith("<- chosen")] == ["harmonics"]
    assert "failed" in rows["compliance"] and failed.failed in rows["compliance"]
    assert "0.0208" in rows["harmonics"] and "0.0220" in rows["none"]
