"""The settings of one calibration problem, typed once.

:class:`FitSettings` is what :func:`~poecal.calibration.fit.calibrate.calibrate`,
:func:`~poecal.calibration.selection.select_terms` and
:func:`~poecal.calibration.fit.calibrate.cross_validate` take (built from their keywords
when not given whole), what a :class:`~poecal.calibration.fit.results.CalibrationResult`
records, and what ``poecal calibrate``'s options build (``cli/options.py``).  No
options dict is passed around: the only dict is the JSON summary's ``options``,
made in one place, :meth:`FitSettings.as_dict`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields

from poecal.calibration.identification.residuals import Sigmas, require_sigmas
from poecal.calibration.identification.spec import ParameterSpec
from poecal.calibration.identification.svd import DEFAULT_RTOL
from poecal.calibration.measurements import Measurements, require_options

__all__ = ["FitSettings"]


@dataclass(frozen=True, eq=False)
class FitSettings:
    """How to fit: the parameter set and terms, the solver, the robust loss, the
    registration, the weights (sigmas), the held-out data and the checks.

    Attributes
    ----------
    parameters : str or ParameterSpec
        A named set (``"full"``, ``"offsets"``, ...) or a spec of one's own.
    method : {"ils", "lm"}
    loss : {"linear", "huber", "soft_l1", "cauchy"}
        Robust loss, per measurement, bending at ``f_scale`` sigmas.
    sigmas : Sigmas
        The a priori measurement (and joint-reading) standard deviations: the weights.
    register : bool or "auto"
    estimate_markers : bool
        With a named set, fit the marker positions too.
    rtol : float
        Relative singular-value threshold of the identifiable subspace.
    max_iterations, ftol, xtol
        The solver's stopping rules.
    outlier_threshold : float
        A posteriori sigmas beyond which a measurement is an outlier.
    holdout : Measurements or None
        Held-out measurements, never fitted.
    terms : str or tuple of str
        Non-geometric terms on top of ``parameters``.
    check_fit : bool
        Refuse a fit that misses the data by more than the reach allows.
    intrinsics : bool
        Refine the model camera's intrinsics with the rest (image points).

    Notes
    -----
    Building one checks ``register``, ``max_iterations`` and ``sigmas`` (in that order)
    as :func:`~poecal.calibration.fit.calibrate.calibrate` always has.
    """

    parameters: str | ParameterSpec = "full"
    method: str = "ils"
    loss: str = "linear"
    f_scale: float = 3.0
    sigmas: Sigmas = Sigmas()
    register: bool | str = "auto"
    estimate_markers: bool = True
    rtol: float = DEFAULT_RTOL
    max_iterations: int = 50
    ftol: float = 1e-12
    xtol: float = 1e-12
    outlier_threshold: float = 3.0
    holdout: Measurements | None = None
    terms: str | tuple[str, ...] = ()
    check_fit: bool = True
    intrinsics: bool = False

    def __post_init__(self) -> None:
        require_options(register=self.register, max_iterations=self.max_iterations)
        require_sigmas(self.sigmas)

    def replace(self, **changes) -> FitSettings:
        """These settings with ``changes`` (field names)."""
        return dataclasses.replace(self, **changes)

    def differs_from_default(self) -> tuple[str, ...]:
        """The fields not at their default (given by identity or equal value)."""
        out = []
        for f in fields(self):
            value, default = getattr(self, f.name), f.default
            if value is default:
                continue
            try:
                same = type(value) is type(default) and bool(value == default)
            except (TypeError, ValueError):
                same = False
            if not same:
                out.append(f.name)
        return tuple(out)

    def spec(self) -> ParameterSpec:
        """The parameter set these settings fit: ``parameters`` with ``terms`` on top."""
        if isinstance(self.parameters, ParameterSpec):
            spec = self.parameters
        else:
            spec = ParameterSpec.named(self.parameters, markers=self.estimate_markers)
        spec = spec.with_terms(self.terms) if self.terms else spec
        return dataclasses.replace(spec, intrinsics=True) if self.intrinsics else spec

    @property
    def parameter_set(self) -> str:
        """The named set, or ``"custom"`` for a spec of one's own."""
        return self.parameters if isinstance(self.parameters, str) else "custom"

    def as_dict(self, n_joints: int) -> dict:
        """The JSON summary's ``options``: what the fit used, in SI units -- the one
        place the settings become a dict (``report/settings.py`` reads it back).

        ``terms`` are those of the fitted set (:meth:`spec`, in ``TERMS`` order); a
        joint sigma is listed per joint of an ``n_joints`` model.
        """
        s = self.sigmas
        return {"parameters": self.parameter_set,
                "method": self.method, "loss": self.loss, "f_scale": self.f_scale,
                "sigma_position_m": s.position_m,
                "sigma_rotation_rad": s.rotation_rad,
                "sigma_joint": (None if s.joint is None
                                else s.joint_sigmas(n_joints).tolist()),
                "rtol": self.rtol, "outlier_threshold": self.outlier_threshold,
                "register": self.register, "estimate_markers": self.estimate_markers,
                "terms": list(self.spec().terms),
                "sigma_pixel_px": s.pixel, "refine_intrinsics": self.intrinsics}
