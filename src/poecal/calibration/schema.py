"""The keys of the JSON summaries, as ``TypedDict`` s: the contract of ``--json``.

The result types of :mod:`poecal.calibration.fit.results` and
:mod:`poecal.calibration.identifiability.analysis` build these dictionaries (``as_dict()``);
:mod:`poecal.report` adds the run header (:class:`poecal.report.summary.Header`)
and writes them.  Every value is SI (metres, radians) unless its key says
otherwise; arrays are lists; a number that is not finite is written as ``null``.
Keys of a ``total=False`` part appear only when they apply (noted at each).

The text (:func:`poecal.report.json_text`) is strict JSON in UTF-8 with only ASCII
characters (others escaped as ``\\uXXXX``), indented by two spaces, one array element
per line.  Every float is written as the shortest decimal that reads back to the same
double, so ``json.loads`` gives the computed values bit for bit.  Every list of
numbers (the per-reading arrays of ``data`` above all) is written by orjson, whose
spelling of a few numbers differs from Python's ``repr`` (``0.00001`` for ``1e-05``,
``1.5e-7`` for ``1.5e-07``): the same values.
"""

from __future__ import annotations

from typing import TypedDict

__all__ = [
    "ErrorStatsDict", "ErrorsDict", "DataBlockDict", "ViewDict", "IntrinsicsDict", "CameraDict",
    "ObservabilityDict", "IdentifiabilityDict", "ParameterRowDict", "IterationDict",
    "OutlierDict", "KeptFixedDict", "RegistrationDict", "AccuracyDict", "HoldoutDict",
    "JointGeometryDict", "FrameGeometryDict", "MarkerGeometryDict", "GeometryDict",
    "StationDict", "CalibrationDict", "CandidateDict", "SelectionDict", "CrossValidationDict",
    "ValidationDict", "PlanConstraintDict", "PlanDict", "PlanRouteDict",
]


class ErrorStatsDict(TypedDict):
    """Error statistics of a model on a measurement set (:class:`ErrorStats`)."""

    n: int  #: measurements
    position_rms: float  #: m (px for image points: quantity "pixel")
    position_max: float  #: m (px for image points)
    position_mean: float  #: m (px for image points)
    rotation_rms: float | None  #: rad; null for position data and image points
    rotation_max: float | None  #: rad; null for position data and image points
    quantity: str  #: "length": position_* in m; "pixel": reprojection errors in px


class _Errors(TypedDict):
    position: list[float]  #: m (px for image points: the reprojection error)


class ErrorsDict(_Errors, total=False):
    """Per-measurement errors, in file order (``position``: px for image points)."""

    rotation: list[float]  #: rad; pose data only
    uv_error: list[list[float]]  #: px, (m, 2): projected minus measured (u, v); image points
    xyz_error: list[list[float]]  #: m, (p, 3): the model's point minus ``xyz``; with ``xyz``


class _View(TypedDict):
    name: str  #: its label (the ``image`` column; else "view 1", ... per joint reading)
    points: int  #: target points seen in it (rows)
    row: int  #: 1-based line number of its first row in ``source``
    outlier: bool  #: RMS (``after``, else ``errors``) > ``view_outlier_factor`` x the median


class ViewDict(_View, total=False):
    """One view (image) of image points (:mod:`poecal.calibration.fit.pixels`)."""

    before: ErrorStatsDict  #: px, the starting model on its rows; calibrations only
    after: ErrorStatsDict  #: px, the calibrated model; calibrations only
    errors: ErrorStatsDict  #: px, the model validated; validations only


class _DataBlock(TypedDict):
    source: str | None  #: the file it was read from
    kind: str  #: "pose", "position" or "pixel"
    rows: list[int]  #: 1-based line number of each measurement in ``source``
    q: list[list[float]]  #: joint readings (rad; m for prismatic joints), (m, n)
    marker: list[str] | None  #: marker name per row ("" = tool origin); null for poses
    #: and image points


class DataBlockDict(_DataBlock, total=False):
    """One measurement set and the errors of the models on it (the report's figures)."""

    station: list[str]  #: station label per row; data with a station column only
    xyz: list[list[float]]  #: m, (p, 3): the measured points (the 3D view's,
    #: :mod:`poecal.calibration.fit.spatial`): per row as read (the marker, a pose's origin)
    #: in its station's frame, every ``xyz_step``-th row; image points: per view, PnP's origin
    xyz_step: int  #: with ``xyz``: row ``i * xyz_step`` is ``xyz[i]`` (at most 5,000 points)
    #: image points only (:mod:`poecal.calibration.fit.pixels`), with ``uv_error`` in the errors:
    quantity: str  #: "pixel": the errors are reprojection errors in px
    setup: str  #: "eye-in-hand" or "eye-to-hand"
    uv: list[list[float]]  #: px, (m, 2): the measured pixel (u, v) of each row
    view: list[str]  #: the view (image) label of each row
    point_ids: list[str]  #: the target point id of each row
    views: list[ViewDict]  #: per view, in order of first appearance
    view_outlier_factor: float  #: a view is an outlier beyond this x ``view_median_rms``
    view_median_rms: float  #: px, the median of the views' RMS (after, else errors)

    before: ErrorsDict  #: the starting (nominal) model; calibrations only
    after: ErrorsDict  #: the calibrated model; calibrations only
    errors: ErrorsDict  #: the model validated; validations only


class IntrinsicsDict(TypedDict):
    """A camera's intrinsics (:class:`~poecal.kinematics.camera.Camera`), OpenCV's model."""

    name: str | None
    fx: float  #: px
    fy: float  #: px
    cx: float  #: px
    cy: float  #: px
    distortion_model: str  #: "plumb_bob", "rational_polynomial" or "equidistant"
    distortion: list[float]  #: the coefficients, OpenCV's order (dimensionless)
    distortion_labels: list[str]  #: their names ("k1", "k2", "p1", ...)
    width: int | None  #: px, the image size; null when unknown
    height: int | None


class CameraDict(IntrinsicsDict):
    """The summary's ``camera`` (image points only): the model's camera (calibrated)."""

    refined: bool  #: the fit refined the intrinsics (``options.refine_intrinsics``)
    nominal: IntrinsicsDict | None  #: the camera as given, when refined; else null


class ObservabilityDict(TypedDict):
    """Observability indices of the scaled identification Jacobian (Sun & Hollerbach)."""

    O1: float
    O2: float
    O3: float
    O4: float
    O5: float


class AccuracyDict(TypedDict):
    """Covariance-predicted 1-sigma position error of the tool point."""

    configurations: int  #: distinct configurations evaluated
    position_std_rms: float  #: m
    position_std_max: float  #: m


class _Identifiability(TypedDict):
    parameters: int  #: parameters estimated
    rank: int  #: numerical rank on these data
    expected_rank: int  #: rank generic, plentiful data of this kind reach
    data_deficient: bool  #: rank < expected_rank
    condition_number: float | None  #: s_1 / s_rank of the column-scaled Jacobian
    observability: ObservabilityDict
    singular_values: list[float]  #: of the column-scaled Jacobian, descending
    unidentifiable_directions: list[str]  #: each null direction in words
    unidentifiable_parameters: list[str]  #: labels of the parameters held at their start
    hints: list[str]  #: plain-language reasons the data may be deficient
    measurements: int  #: rows of the data
    equations: int  #: scalar equations (6 per pose, 3 per position)


class IdentifiabilityDict(_Identifiability, total=False):
    """What the data determine
    (:class:`~poecal.calibration.identifiability.analysis.Identifiability`)."""

    predicted_accuracy: AccuracyDict  #: from :func:`poecal.analyze` only


class ParameterRowDict(TypedDict):
    """One estimated parameter."""

    parameter: str  #: label, e.g. "joint elbow: axis tilt about (+1.00, +0.00, +0.00) (rad)"
    unit: str  #: "rad", "m" or "1"
    nominal: float  #: starting value (0 for axis, tool and base deviations)
    calibrated: float  #: nominal + change
    change: float  #: total change from the starting model
    std_error: float  #: 1-sigma standard error (a priori sigmas); 0 when held
    identifiable: bool  #: false: held at its starting value


class IterationDict(TypedDict):
    """One solver iteration (the last entry is the final state)."""

    iteration: int
    cost: float  #: 0.5 |r|^2 of the scaled residuals, before the step
    step: float  #: norm of the step in column-scaled variables
    damping: float  #: Levenberg-Marquardt damping (0 for ILS)


class OutlierDict(TypedDict):
    """A measurement (for image points: a corner) whose scaled residual exceeds the
    outlier threshold."""

    index: int  #: 0-based index into the measurements
    row: int  #: 1-based line number in the data file
    scaled_error: float  #: RMS scaled residual per row, in a priori sigmas
    normalized_error: float  #: the same in a posteriori sigmas (``scaled_error / outlier_scale``)


class KeptFixedDict(TypedDict):
    """A frame or marker the calibration left where it started
    (:func:`poecal.calibration.identifiability.undetermined.kept_fixed`)."""

    frame: str  #: "tool", "base" or "marker NAME"
    estimated: bool  #: in the parameter set (kept only where its parameters were held)
    rotation_undetermined: int  #: orientation directions (0-3) the data cannot determine
    position_undetermined: int  #: position directions (0-3) the data cannot determine;
    #: both 0 for a frame the data could determine but the parameter set leaves out
    kept_at: str  #: "nominal" or "its registered start" (the base after registration)
    matched_by: list[str]  #: the estimated blocks a change of the frame is matched by
    text: str  #: the statement the command prints and the report shows


class HoldoutDict(TypedDict):
    """The held-out measurement set, never fitted."""

    poses: int  #: measurements
    before: ErrorStatsDict  #: the starting model (the nominal, base registered if it was)
    before_unregistered: ErrorStatsDict | None  #: the nominal as given; null: not registered
    after: ErrorStatsDict  #: the calibrated model


class _JointGeometry(TypedDict):
    name: str
    type: str  #: "revolute", "prismatic" or "helical"
    axis_nominal: list[float]  #: unit direction
    axis_calibrated: list[float]
    axis_change_rad: float  #: angle between the two directions
    offset_nominal: float  #: rad (m for prismatic)
    offset_calibrated: float


class JointGeometryDict(_JointGeometry, total=False):
    """One joint axis, nominal against calibrated, base frame at home."""

    point_nominal: list[float]  #: point of the axis nearest the base origin (m); not prismatic
    point_calibrated: list[float]
    point_change_m: float  #: distance of the nominal point from the calibrated axis


class FrameGeometryDict(TypedDict):
    """The tool frame (``M``) or the base frame, nominal against calibrated."""

    position_nominal: list[float]  #: m
    position_calibrated: list[float]
    position_change_m: float
    rotation_change_rad: float


class MarkerGeometryDict(TypedDict):
    """One marker (tool-frame point), nominal against calibrated."""

    name: str
    fixed: bool  #: never estimated
    position_nominal: list[float]  #: m, tool frame
    position_calibrated: list[float]
    change_m: float


class GeometryDict(TypedDict):
    joints: list[JointGeometryDict]
    tool: FrameGeometryDict
    markers: list[MarkerGeometryDict]
    base: FrameGeometryDict
    base_start: list[list[float]]  #: 4x4, the base the fit started from (registered if it was)
    base_calibrated: list[list[float]]  #: 4x4, the calibrated base in the measurement frame


class StationDict(TypedDict):
    """One instrument station of a calibration
    (:mod:`poecal.calibration.identification.stations`)."""

    name: str  #: the label of the data's ``station`` column
    reference: bool  #: its pose was held (the measurement frame's own station)
    readings: int  #: rows measured from it
    pose: list[list[float]]  #: 4x4, the station frame in the measurement frame
    position: list[float]  #: m, the station origin in the measurement frame
    position_std: list[float] | None  #: m, per axis of the measurement frame; null: held
    rotation_std: list[float] | None  #: rad, about the station's own axes; null: held
    before: ErrorStatsDict  #: the starting model (new stations located in closed form)
    after: ErrorStatsDict  #: the calibrated model on this station's readings


class _Calibration(TypedDict):
    kind: str  #: "pose", "position" or "pixel"
    model_name: str  #: the nominal model's name
    poses: int  #: measurements fitted
    parameters: int
    identifiable: int  #: rank
    expected_identifiable: int  #: expected rank
    iterations: int
    converged: bool
    message: str  #: why the solver stopped
    registered: bool  #: the base frame was registered in closed form first
    before: ErrorStatsDict  #: the model the fit started from on the calibration data: the
    #: nominal, with its base (and stations) registered when ``registered`` (the "nominal
    #: (base registered)" row)
    before_unregistered: ErrorStatsDict | None  #: the nominal as given (its own base frame),
    #: before registration; null when not registered (then equal to ``before``)
    after: ErrorStatsDict  #: the calibrated model on the calibration data
    variance_factor: float  #: chi^2 / (rows - rank) = r'Wr / (m - rank) of the a priori
    #: scaled residuals, about 1 when the sigmas are right
    variance_factor_position: float | None  #: the same over the position rows alone
    variance_factor_rotation: float | None  #: over the rotation rows alone; null: positions
    variance_factor_ok: bool  #: within ``VARIANCE_FACTOR_RANGE`` (0.25 to 4); else warned
    outlier_scale: float  #: the a posteriori sigma unit outliers are judged against (1 = the
    #: a priori sigmas): sqrt of the variance factor of the measurements that are not outliers
    warnings: list[str]  #: what the fit's user must know (the command prints each as
    #: ``poecal: warning: ...``): not converged, variance factor far from 1, a compliance
    #: negative by more than 2 standard errors (physically impossible; its likely cause)
    kept_fixed: list[KeptFixedDict]  #: frames and markers left where they started
    identifiability: IdentifiabilityDict
    outliers: list[OutlierDict]  #: beyond ``options.outlier_threshold`` a posteriori sigmas
    parameter_table: list[ParameterRowDict]
    history: list[IterationDict]
    options: dict  #: the options of :func:`poecal.calibrate` (parameters, method, ...)
    data: dict[str, DataBlockDict]  #: "calibration" and, with held-out data, "holdout"
    predicted_accuracy: dict[str, AccuracyDict]  #: same keys as ``data``
    geometry: GeometryDict
    stations: list[StationDict]  #: [] without a station column; else every station with readings


class CalibrationDict(_Calibration, total=False):
    """A calibration (:meth:`CalibrationResult.as_dict`)."""

    holdout: HoldoutDict  #: with held-out data only
    camera: CameraDict  #: image points only


class CandidateDict(TypedDict):
    """One row of the term-selection table (:class:`poecal.calibration.selection.Selection`)."""

    terms: list[str]  #: [] = geometric; "compliance", "harmonics1", "harmonics2"
    name: str  #: the terms joined by "+", or "geometric"
    parameters: int
    rank: int  #: identifiable parameters on these data
    expected_rank: int
    identifiable: bool  #: rank == parameters
    cv_position_rms: float  #: m, held-out (k-fold, grouped by configuration)
    cv_position_max: float  #: m
    cv_rotation_rms: float | None  #: rad, pose data; null for positions
    fit_position_rms: float  #: m, on the data it was fitted to
    score: float  #: m^2, mean over configurations of the held-out squared position error
    gain: float  #: m^2, how much it lowers the geometric score (paired by configuration)
    gain_se: float  #: m^2, the standard error of ``gain``
    supported: bool  #: gain > 2 gain_se (never for the geometric candidate)
    difference: float  #: m^2, score minus the best supported candidate's (paired)
    difference_se: float  #: m^2, its standard error
    chosen: bool


class SelectionDict(TypedDict):
    """``--select``: the table the choice was made from."""

    k: int  #: folds
    grouped_by: str  #: "configuration"
    refit: bool  #: folds solved to convergence (true) or one step from the all-data fit
    rule: str  #: the decision rule, in words
    chosen: list[str]  #: the chosen terms ([] = geometric)
    candidates: list[CandidateDict]


class CrossValidationDict(TypedDict):
    """k-fold cross-validation (:class:`CrossValidation`)."""

    k: int
    before: ErrorStatsDict  #: the starting model on all measurements
    after: ErrorStatsDict  #: the held-out errors of the k fits, pooled
    folds: list[ErrorStatsDict]


class RegistrationDict(TypedDict):
    """``validate --register``: the base frame (and station poses) refitted to the data."""

    base_shift_m: float  #: how far the base frame's origin moved
    base_rotation_rad: float  #: the angle it turned
    stations: list[str]  #: stations whose pose was refitted as well ([] without)
    before: ErrorStatsDict  #: the model as given, before the refit


class _Validation(TypedDict):
    kind: str
    model_name: str
    poses: int
    errors: ErrorStatsDict  #: of the model (after the refit with ``registration``)
    data: dict[str, DataBlockDict]  #: "calibration": the data validated on


class ValidationDict(_Validation, total=False):
    """A model's errors on data, without a fit."""

    registration: RegistrationDict  #: with ``--register`` only
    camera: CameraDict  #: image points only


class PlanConstraintDict(TypedDict):
    """How many candidate configurations survived one constraint of a plan."""

    #: "n_candidates" / "candidates" (drawn / given), "margin", "range", "cone"; "pool"
    #: (last, random candidates only) when more survive than the pool holds: the first
    #: ``n_candidates`` (``--pool``) are kept, so the last ``remaining`` is ``candidates``
    constraint: str
    description: str  #: the constraint in words
    remaining: int  #: candidates left after it (and the ones before)


class PlanRouteDict(TypedDict):
    """What a plan drives: its configurations in order with a via configuration in every
    move between consecutive ones that the constraints refuse (the cell, self-collision)."""

    q: list[list[float]]  #: every configuration to drive to, in order (rad; m prismatic);
    #: the planned ones (``measure`` true, in the order of ``PlanDict.q``) and the vias
    measure: list[bool]  #: true where the configuration is measured, false on a via
    blocked: list[int]  #: indices into ``q`` whose move into them (from the row before, or
    #: from ``start`` for index 0) is still refused: no via repaired it; do not drive it
    reasons: list[str]  #: per blocked index, the first refusing check ("cell: upper_arm_link
    #: and floor at 40% of the move")


class PlanDict(TypedDict):
    """A measurement plan (:class:`poecal.calibration.planning.Plan`, ``poecal plan --json``).

    Predicted accuracies are the linearized covariance of a calibration on the
    planned configurations with the a priori sigmas, RMS over the evaluation
    configurations (random, within the joint limits) and the measured points.
    """

    kind: str  #: "pose", "position" or "pixel" (an image of the target at each)
    markers: list[str]  #: the markers measured at each configuration ("" = tool origin)
    configurations: int  #: N, configurations planned
    parameters: int  #: parameters of the set
    rank: int  #: dimension of the identifiable subspace planned in
    expected_rank: int  #: rank generic, plentiful data reach
    candidates: int  #: candidate configurations the plan was chosen from
    constraints: list[PlanConstraintDict]  #: in the order applied
    criterion: str  #: "I", "D", "O1" or "O3"
    value: float  #: the plan's criterion (I: m^2; D: log det; O1, O3: singular values)
    position_std_rms: float  #: m, predicted 1-sigma position error (sqrt of I)
    random_value: float | None  #: median criterion of random N-subsets of the candidates
    random_position_std_rms: float | None  #: m, the same for the accuracy
    random_draws: int  #: random subsets drawn per count (1 when the plan takes every candidate)
    random_equivalent: int | None  #: fewest random configurations reaching the plan's
    #: accuracy (median); null when all the candidates do not
    evaluation_configurations: int  #: configurations the accuracy is averaged over
    excursions: int  #: DETMAX excursions that improved the design
    move_time: float | None  #: s, driving ``route.q`` (``q`` and its vias) in its order from
    #: ``start`` (each move ``max_i |dq_i| / vmax_i``); null when the joint speeds are unknown
    unordered_move_time: float | None  #: s, the same in the order DETMAX chose them
    start: list[float] | None  #: the configuration the moves start from; null if none
    q: list[list[float]]  #: the planned configurations in the order to drive them (rad; m
    #: for prismatic joints; DETMAX's order when ``move_time`` is null; with a known order,
    #: a revolute joint spanning a turn or more at its angle nearest the range's middle)
    route: PlanRouteDict | None  #: what to drive: ``q`` with its via configurations
