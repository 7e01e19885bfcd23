"""The commands' options as frozen objects, converted from the arguments once, at the edge."""

from __future__ import annotations

import argparse
import dataclasses
import math
from dataclasses import asdict, dataclass

import poecal
from poecal import GRAVITY_RANGE, MIN_LOAD_KG
from poecal.errors import DataError, IdentifiabilityError, ModelError
from poecal.io import NUMBER, is_number

__all__ = ["ModelSource", "FitOptions", "TermOptions", "positive", "sigmas", "split_names",
           "numbers"]

def positive(value: float, option: str, *, zero: bool = False) -> float:
    """``value`` if it is a finite number > 0 (>= 0 with ``zero``), else a DataError."""
    if not ((value >= 0 if zero else value > 0) and value < float("inf")):
        raise DataError(f"must be a {'non-negative' if zero else 'positive'} number, got "
                        f"{value}", where=option)
    return value


def sigmas(position_um: float, rotation_urad: float) -> poecal.Sigmas:
    """The a priori sigmas of ``--sigma-position-um`` and ``--sigma-rotation-urad`` (µm,
    µrad) in SI: each a positive number, else a DataError naming its option."""
    return poecal.Sigmas(position_m=positive(position_um, "--sigma-position-um") * 1e-6,
                         rotation_rad=positive(rotation_urad, "--sigma-rotation-urad") * 1e-6)


#: ``--sigma-joint-urad``: 0 (exact readings) or this range, µrad (µm for prismatic
#: joints).  1e-3 is the floor of the other --sigma-* options; a reading uncertain by
#: more than 1e6 µrad (a radian, or a metre) says nothing about the joint, and far
#: beyond that the whitening of the errors in variables leaves no equation at all
#: (1e300 reads as "no parameter is identifiable").
JOINT_SIGMA_URAD = (1e-3, 1e6)


def joint_sigma(value: float) -> float:
    """One ``--sigma-joint-urad`` value if it is 0 or within :data:`JOINT_SIGMA_URAD`."""
    lo, hi = JOINT_SIGMA_URAD
    positive(value, "--sigma-joint-urad", zero=True)
    if value != 0 and not lo <= value <= hi:
        raise DataError(f"must be 0 (exact readings) or from {lo:g} to {hi:g} µrad (µm for "
                        f"prismatic joints), got {value:g}", where="--sigma-joint-urad")
    return value


def split_names(text: str | None, option: str | None = None) -> tuple[str, ...]:
    """``"a, b,c"`` -> ``("a", "b", "c")``; None -> ``()``.  With ``option``, a name
    given twice is a DataError naming the option."""
    names = tuple(n.strip() for n in (text or "").split(",") if n.strip())
    twice = sorted({n for n in names if names.count(n) > 1})
    if option and twice:
        raise DataError(f"{', '.join(map(repr, twice))} given twice", where=option)
    return names


def marker_names(model: poecal.RobotModel, text: str | None, source: str,
                 option: str = "--markers") -> list[str] | None:
    """The markers ``option`` names (None: not given), each one of ``model``'s, else a
    ModelError naming the model file ``source`` and the option."""
    names = list(split_names(text, option)) or None
    for m in names or ():
        if m not in model.marker_names:
            raise ModelError(f"the model has no marker {m!r} (it has "
                             f"{', '.join(model.marker_names) or 'none'})",
                             source=source, where=option)
    return names


def numbers(text: str, option: str, count: int | None = None) -> tuple[float, ...]:
    """``"1, 2,3"`` -> ``(1.0, 2.0, 3.0)``, finite numbers only, else a DataError."""
    out = []
    for part in text.split(","):
        if not NUMBER.fullmatch(part.strip()):  # float() would take "1_0", "٣", "nan"
            if is_number(part.strip()):  # written as NaN or infinity
                raise DataError(f"{part.strip()!r} is not a finite number", where=option)
            raise DataError(f"{part.strip()!r} is not a number", where=option)
        x = float(part.strip())
        if not math.isfinite(x):
            raise DataError(f"{part.strip()!r} is not a finite number", where=option)
        out.append(x)
    if count is not None and len(out) != count:
        raise DataError(f"expected {count} comma-separated numbers, got {len(out)}",
                        where=option)
    return tuple(out)


@dataclass(frozen=True)
class TermOptions:
    """``--terms``/``--select``, the load data and the joint-reading sigmas."""

    terms: tuple[str, ...] = ()
    select: bool = False
    folds: int = 5
    payloads: tuple[tuple[float, tuple[float, ...]], ...] = ()
    gravity: tuple[float, ...] | None = None
    sigma_joint_urad: tuple[float, ...] | None = None

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> TermOptions:
        terms = split_names(getattr(args, "terms", None))
        poecal.ParameterSpec().with_terms(terms)  # unknown names fail here, before any work
        folds = getattr(args, "folds", 5)
        if getattr(args, "select", False) and folds < 2:
            raise DataError(f"must be at least 2, got {folds}", where="--folds")
        payloads = []
        for text in getattr(args, "payload", None) or ():
            mass, at, point = text.partition("@")
            if not at:
                raise DataError(f"expected KG@X,Y,Z, got {text!r}", where="--payload")
            m = positive(numbers(mass, "--payload", 1)[0], "--payload")
            if m < MIN_LOAD_KG and ("compliance" in terms or getattr(args, "select", False)):
                raise DataError(f"compliance terms need a payload of at least {MIN_LOAD_KG:g} "
                                f"kg: a lighter load bends no joint measurably, so its "
                                f"compliance is not identifiable; got {m:.3g} kg (give the "
                                "mass in kg)", where="--payload")
            payloads.append((m, numbers(point, "--payload", 3)))
        gravity = getattr(args, "gravity", None)
        g = None if gravity is None else numbers(gravity, "--gravity", 3)
        if g is not None and "compliance" in terms:
            lo, hi = GRAVITY_RANGE
            size = math.hypot(*g)
            if not lo <= size <= hi:
                raise DataError(f"compliance terms need a gravity vector of {lo:g} to {hi:g} "
                                f"m/s^2 (e.g. 0,0,-9.81), got {size:.3g} m/s^2",
                                where="--gravity")
        sj = getattr(args, "sigma_joint_urad", None)
        sig = None if sj is None else tuple(joint_sigma(x)
                                            for x in numbers(sj, "--sigma-joint-urad"))
        return cls(terms, getattr(args, "select", False), folds, tuple(payloads), g, sig)

    def prepare(self, model: poecal.RobotModel) -> poecal.RobotModel:
        """``model`` with the given payloads and gravity; joint sigmas that are neither one
        value nor one per joint of ``model`` are a DataError naming the option."""
        sig = self.sigma_joint_urad
        if sig is not None and len(sig) not in (1, model.n_joints):
            raise DataError(f"joint sigmas: expected 1 or {model.n_joints} values, got "
                            f"{len(sig)} (one value, or one per joint of {model.name})",
                            where="--sigma-joint-urad")
        try:
            for i, (mass, point) in enumerate(self.payloads):
                model = poecal.with_payload(model, mass, point, name=f"payload {i + 1}")
        except poecal.ModelError as e:
            raise DataError(e.message, where="--payload") from None
        if self.gravity is not None:
            try:
                model = poecal.with_gravity(model, self.gravity)
            except poecal.ModelError as e:
                raise DataError(e.message, where="--gravity") from None
        return model

    def record(self) -> dict:
        """The options as given, for the summary's ``cli_options``."""
        return asdict(self)

    def settings(self, fit: FitOptions, holdout: poecal.Measurements | None = None
                 ) -> poecal.FitSettings:
        """``fit``'s settings (:meth:`FitOptions.settings`) with the terms and the joint
        sigmas (SI: rad, m)."""
        settings = fit.settings(holdout)
        if self.sigma_joint_urad is not None:
            joint = tuple(x * 1e-6 for x in self.sigma_joint_urad)
            settings = settings.replace(sigmas=dataclasses.replace(
                settings.sigmas, joint=joint[0] if len(joint) == 1 else joint))
        return settings.replace(terms=self.terms) if self.terms else settings


@dataclass(frozen=True)
class ModelSource:
    """Where the model comes from: ``MODEL`` and the URDF chain options."""

    spec: str
    base_link: str | None = None
    tip_link: str | None = None
    marker_links: tuple[str, ...] = ()

    @classmethod
    def from_args(cls, args: argparse.Namespace, name: str = "model") -> ModelSource:
        return cls(getattr(args, name), args.base_link, args.tip_link,
                   split_names(args.marker_links))

    def load(self) -> poecal.RobotModel:
        return poecal.load_any_model(self.spec, base_link=self.base_link,
                                     tip_link=self.tip_link, marker_links=self.marker_links)


@dataclass(frozen=True)
class FitOptions:
    """The options of ``poecal calibrate`` that shape the fit."""

    parameters: str = "full"
    method: str = "ils"
    loss: str = "linear"
    sigma_position_um: float = 10.0
    sigma_rotation_urad: float = 100.0
    register: bool | str = "auto"
    max_iterations: int = 50
    allow_deficient: bool = False

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> FitOptions:
        return cls(args.parameters, args.method, args.loss,
                   positive(args.sigma_position_um, "--sigma-position-um"),
                   positive(args.sigma_rotation_urad, "--sigma-rotation-urad"),
                   args.register, args.max_iterations, args.allow_deficient)

    @property
    def sigmas(self) -> poecal.Sigmas:
        return sigmas(self.sigma_position_um, self.sigma_rotation_urad)

    def settings(self, holdout: poecal.Measurements | None = None) -> poecal.FitSettings:
        """The :class:`poecal.FitSettings` these options make (with the held-out data)."""
        return poecal.FitSettings(parameters=self.parameters, method=self.method,
                                  loss=self.loss, sigmas=self.sigmas, register=self.register,
                                  max_iterations=self.max_iterations, holdout=holdout)

    def record(self) -> dict:
        """The options as given, for the summary's ``cli_options``."""
        d = asdict(self)
        del d["allow_deficient"]
        return d

    def check_identifiable(self, result: poecal.CalibrationResult,
                           meas: poecal.Measurements) -> None:
        """Refuse a data-deficient fit unless ``--allow-deficient`` (no output is written)."""
        ident = result.identifiability
        if not ident.data_deficient or self.allow_deficient:
            return
        what = ident.describe()
        reason = (f" ({ident.hints[0]})" if ident.hints else f" (e.g. {what[0]})" if what
                  else "")
        raise IdentifiabilityError(
            f"the data determine only {ident.rank} of the {ident.expected_rank} identifiable "
            f"parameters of the '{self.parameters}' set{reason}; measure more varied "
            "configurations, choose a smaller --parameters set, or pass --allow-deficient",
            source=meas.source)
