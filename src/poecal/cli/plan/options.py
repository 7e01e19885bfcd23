"""The options of ``poecal plan`` as frozen objects (:class:`PlanOptions`; the target in
view of image points, :class:`ViewOptions`): checked once from the command line, in SI
where the library takes SI, and handed to :func:`poecal.plan_configurations` as its
keyword arguments."""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import asdict, dataclass

import numpy as np

import poecal
from poecal.cli import arguments
from poecal.cli.camera import CameraOptions, add_camera
from poecal.cli.options import numbers, positive, sigmas, split_names
from poecal.cli.plans import option_errors
from poecal.errors import DataError

__all__ = ["PlanOptions", "ViewOptions", "add_motion", "add_tracker", "add_view"]


def add_motion(p: argparse.ArgumentParser) -> None:
    """``--start`` and ``--joint-speed-deg-s``: where the moves start and how fast."""
    p.add_argument("--start", metavar="Q1,...,Qn",
                   help="the robot's configuration the plan starts from, one value per joint "
                        "in the plan's units (radians, or degrees with --degrees; metres for "
                        "prismatic joints); write --start=-1,... when Q1 is negative")
    p.add_argument("--joint-speed-deg-s", metavar="V[,V...]",
                   help="joint speed limits: one for every joint or one per joint, deg/s "
                        "(mm/s for prismatic joints); default the model's (a URDF's <limit "
                        "velocity>, a model file's max_speed). The plan is written in the "
                        "order of least total move time (each move max |dq_i| / v_i)")


def add_tracker(p: argparse.ArgumentParser) -> None:
    """``--tracker``, ``--range``, ``--cone``, ``--min-distance-deg``: where the plan may go."""
    p.add_argument("--tracker", metavar="X,Y,Z",
                   help="tracker position in the measurement frame, m (default: its origin; "
                        "write --tracker=-1,0,0 when X is negative)")
    p.add_argument("--range", metavar="MIN,MAX",
                   help="keep every measured point MIN to MAX m from the tracker")
    p.add_argument("--cone", metavar="DX,DY,DZ,DEG",
                   help="keep every measured point within DEG degrees of the tracker's "
                        "viewing direction D (--cone=-1,0,0,40 when DX is negative)")
    p.add_argument("--min-distance-deg", type=arguments.number(), default=0.0, metavar="DEG",
                   help="least joint-space distance between planned configurations (degrees, "
                        "Euclidean over the revolute joints; default 0)")


@dataclass(frozen=True)
class PlanOptions:
    """The options of ``poecal plan`` (SI where the library takes SI)."""

    n: int
    criterion: str = "I"
    parameters: str = "full"
    kind: str | None = None
    markers: tuple[str, ...] = ()
    margin: float = 0.05
    tracker: tuple[float, ...] | None = None
    range_m: tuple[float, ...] | None = None
    cone: tuple[float, ...] | None = None
    min_distance_deg: float = 0.0
    pool: int = 2000
    seed: int = 0
    degrees: bool = False
    sigma_position_um: float = 10.0
    sigma_rotation_urad: float = 100.0
    start: tuple[float, ...] | None = None
    joint_speed_deg_s: tuple[float, ...] | None = None

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> PlanOptions:
        def vector(text: str | None, option: str, count: int) -> tuple[float, ...] | None:
            return None if text is None else numbers(text, option, count)

        if args.seed < 0:
            raise DataError(f"must be 0 or more, got {args.seed}", where="--seed")
        if not 0 <= args.limits_margin < 0.5:
            raise DataError(f"must be at least 0 and below 0.5, got {args.limits_margin:g}",
                            where="--limits-margin")
        opts = cls(args.configurations, args.criterion, args.parameters, args.kind,
                   split_names(args.markers, "--markers"), args.limits_margin,
                   vector(args.tracker, "--tracker", 3), vector(args.range, "--range", 2),
                   vector(args.cone, "--cone", 4),
                   positive(args.min_distance_deg, "--min-distance-deg", zero=True),
                   args.pool, args.seed, args.degrees,
                   positive(args.sigma_position_um, "--sigma-position-um"),
                   positive(args.sigma_rotation_urad, "--sigma-rotation-urad"),
                   vector(args.start, "--start", None),
                   vector(args.joint_speed_deg_s, "--joint-speed-deg-s", None))
        opts.instrument()  # a bad --range or --cone fails here, before any work
        return opts

    def instrument(self) -> poecal.Tracker | None:
        """The tracker constraints (at the measurement-frame origin unless --tracker)."""
        if self.range_m is None and self.cone is None:
            return None
        with option_errors():
            return poecal.Tracker(
                position=self.tracker or (0.0, 0.0, 0.0),
                range_m=self.range_m or (0.0, float("inf")),
                cone_axis=None if self.cone is None else self.cone[:3],
                cone_half_angle=np.pi if self.cone is None else np.deg2rad(self.cone[3]))

    def kwargs(self) -> dict:
        """Keyword arguments of :func:`poecal.plan_configurations` (but the candidates)."""
        return {"kind": self.kind, "markers": self.markers or None,
                "parameters": self.parameters, "criterion": self.criterion,
                "n_candidates": self.pool, "margin": self.margin, "tracker": self.instrument(),
                "min_distance": np.deg2rad(self.min_distance_deg),
                "sigmas": sigmas(self.sigma_position_um, self.sigma_rotation_urad),
                "rng": np.random.default_rng(self.seed)}

    def motion(self, model: poecal.RobotModel) -> dict:
        """``start`` and ``joint_speeds`` of :func:`poecal.plan_configurations`, in SI (the
        revolute joints' degrees with ``--degrees`` and deg/s to radians, mm/s to m/s)."""
        n, rev = model.n_joints, ~model.prismatic
        out: dict = {"start": None, "joint_speeds": None}
        if self.start is not None:
            if len(self.start) != n:
                raise DataError(f"expected {n} comma-separated numbers (one per joint), got "
                                f"{len(self.start)}", where="--start")
            q = np.array(self.start)
            out["start"] = np.where(rev & self.degrees, np.deg2rad(q), q)
        if self.joint_speed_deg_s is not None:
            v = np.array(self.joint_speed_deg_s)
            if len(v) not in (1, n):
                raise DataError(f"expected 1 or {n} comma-separated numbers, got {len(v)}",
                                where="--joint-speed-deg-s")
            if not np.all(v > 0):
                raise DataError("joint speeds must be positive", where="--joint-speed-deg-s")
            out["joint_speeds"] = np.where(rev, np.deg2rad(v), v / 1000.0)
        return out

    def record(self) -> dict:
        """The options as given, for the JSON's ``options``."""
        return asdict(self)


#: ``--view-*`` options -> the fields of :class:`ViewOptions` they set.
_VIEW = {"--view-fraction": "fraction", "--view-margin-px": "margin_px",
         "--max-view-angle-deg": "max_angle_deg", "--view-distance": "distance_m"}


def add_view(p: argparse.ArgumentParser) -> None:
    """The image-point options (:func:`poecal.cli.camera.add_camera`) and what the
    camera must see at every planned configuration."""
    add_camera(p)
    g = p.add_argument_group(
        "target in view (with --target: a plan of images; the model must carry the camera "
        "setup's frames, e.g. from calibrate --parameters frames on a few images)")
    g.add_argument("--view-fraction", type=arguments.number(), metavar="F",
                   help="share of the target's points every image must see, 0 < F <= 1 "
                        "(default 1: all; a checkerboard is found only whole)")
    g.add_argument("--view-margin-px", type=arguments.number(), metavar="PX",
                   help="least distance of a seen point from the image's edge, px "
                        "(default 20)")
    g.add_argument("--max-view-angle-deg", type=arguments.number(), metavar="DEG",
                   help="largest angle between the optical axis and a board's normal, "
                        "degrees (default 60)")
    g.add_argument("--view-distance", metavar="MIN,MAX",
                   help="keep the target's centre MIN to MAX m from the camera (default "
                        "any)")


@dataclass(frozen=True)
class ViewOptions:
    """The camera options and the target-in-view limits as given (None: the library's
    default)."""

    camera: CameraOptions
    fraction: float | None = None
    margin_px: float | None = None
    max_angle_deg: float | None = None
    distance_m: tuple[float, ...] | None = None

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> ViewOptions:
        distance = (None if args.view_distance is None else
                    numbers(args.view_distance, "--view-distance", 2))
        opts = cls(CameraOptions.from_args(args), args.view_fraction, args.view_margin_px,
                   args.max_view_angle_deg, distance)
        if opts.camera.target is None:
            given = [o for o, f in _VIEW.items() if getattr(opts, f) is not None]
            if given or opts.camera.camera is not None:
                raise DataError("goes with --target (the target the camera is to see)",
                                where=given[0] if given else "--camera")
        return opts

    def kwargs(self, model: poecal.RobotModel, target: poecal.Target | None,
               kwargs: dict) -> dict:
        """``kwargs`` of :func:`poecal.plan_configurations` with, given a ``target``, its
        ``view`` (a :class:`poecal.TargetInView`) and ``sigmas`` with ``--sigma-pixel``
        (the library's argument names in errors: :func:`poecal.cli.plans.option_errors`)."""
        if target is None:
            return kwargs
        if model.camera is None:
            raise DataError(f"the model {model.name!r} has no camera: give its intrinsics "
                            "(--camera CAM.yaml) to plan images", where="--camera")
        given = {"fraction": self.fraction, "margin_px": self.margin_px,
                 "max_angle": None if self.max_angle_deg is None else
                 float(np.deg2rad(self.max_angle_deg)), "distance_m": self.distance_m}
        view = poecal.TargetInView(target, self.camera.setup,
                                   **{k: v for k, v in given.items() if v is not None})
        return {**kwargs, "view": view,
                "sigmas": dataclasses.replace(kwargs["sigmas"], pixel=self.camera.sigma_pixel)}

    def record(self) -> dict:
        """The options as given, for the JSON's ``options``."""
        camera = {k: v for k, v in self.camera.record().items() if k != "refine_intrinsics"}
        return {**camera, **{k: v for k, v in asdict(self).items() if k != "camera"}}
