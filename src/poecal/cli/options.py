"""The commands' options as frozen objects, converted from the arguments once, at the edge."""

from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass

import poecal
from poecal.errors import DataError, IdentifiabilityError

__all__ = ["ModelSource", "FitOptions", "positive", "split_names"]


def positive(value: float, option: str, *, zero: bool = False) -> float:
    """``value`` if it is a finite number > 0 (>= 0 with ``zero``), else a DataError."""
    if not ((value >= 0 if zero else value > 0) and value < float("inf")):
        raise DataError(f"must be a {'non-negative' if zero else 'positive'} number, got "
                        f"{value}", where=option)
    return value


def split_names(text: str | None) -> tuple[str, ...]:
    """``"a, b,c"`` -> ``("a", "b", "c")``; None -> ``()``."""
    return tuple(n.strip() for n in (text or "").split(",") if n.strip())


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
        return poecal.Sigmas(position_m=self.sigma_position_um * 1e-6,
                             rotation_rad=self.sigma_rotation_urad * 1e-6)

    def calibrate_kwargs(self) -> dict:
        """Keyword arguments of :func:`poecal.calibrate`."""
        return {"parameters": self.parameters, "method": self.method, "loss": self.loss,
                "sigmas": self.sigmas, "register": self.register,
                "max_iterations": self.max_iterations}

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
