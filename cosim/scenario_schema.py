"""The scenario schema: one frozen dataclass per TOML table, so that a run is a function of plain data.

Every key of a scenario file is a field here, except the controller's settings: ``[controller]`` and
``[controller.estimator]`` hold the fields of :class:`controller.ControllerSettings` and
:class:`controller.EstimatorSettings` themselves (their one definition, defaults and checks), which
:class:`ControllerSpec` carries as ``settings``. The built-in files in ``cosim/scenarios/`` document
every key (``cosim scenario show``).

The controller package is imported on first use, not here: starting the CLI imports no numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from controller.model import LTIModel
    from controller.settings import ControllerSettings

BUILTIN_FMU_PREFIX = "builtin:"

INLINE = {"inline": True}
"""Field metadata: the field's own keys sit in the enclosing table (``[controller]`` holds the settings)."""

FILLED_BY_LOADER = {"filled_by_loader": True}
"""Field metadata: the loader fills the field in; a file may not set it."""


@dataclass(frozen=True)
class Variables:
    """Names of the FMU variables that play each role."""

    input: str = "u"  # the motor current the controller sets [A]
    position: str = "position"  # the measured position [m]
    velocity: str = "velocity"  # optional, logged when present [m/s]; "" = none
    disturbance: str = "disturbance"  # optional acting disturbance, logged when present [A]; "" = none


@dataclass(frozen=True)
class PlantSpec:
    """[plant]: the FMU that is simulated."""

    fmu: str = "builtin:linear_motor"  # "builtin:NAME" or a path to a co-simulation FMU
    fmi_version: int = 2  # for built-in plants: 2 or 3
    variables: Variables = field(default_factory=Variables)
    parameters: dict[str, Any] = field(default_factory=dict)  # FMU parameters by name


def _paper_model() -> LTIModel:
    from controller.model import PAPER_MODEL

    return PAPER_MODEL


@dataclass(frozen=True)
class ModelSpec:
    """[controller.model]: the controller's discrete model x+ = A x + B u, y = C x (default: the
    paper's, ``controller.PAPER_MODEL``); or ``file``, a model file whose [model] table has these
    keys (as ``cosim identify`` writes), relative to the scenario file."""

    file: str | None = None
    dt: float = field(default_factory=lambda: _paper_model().dt)
    A: list[list[float]] = field(default_factory=lambda: _paper_model().A.tolist())
    B: list[list[float]] = field(default_factory=lambda: _paper_model().B.tolist())
    C: list[list[float]] = field(default_factory=lambda: _paper_model().C.tolist())

    def lti(self) -> LTIModel:
        """The model as the controller takes it (shapes checked there)."""
        import numpy as np

        from controller.model import LTIModel

        return LTIModel(A=np.array(self.A, float), B=np.array(self.B, float), C=np.array(self.C, float), dt=self.dt)


def _default_settings() -> ControllerSettings:
    from controller.settings import ControllerSettings

    return ControllerSettings()


@dataclass(frozen=True)
class ControllerSpec:
    """[controller]: which controller, its model and its settings."""

    kind: str = "offset-free-eompc"  # offset-free-eompc | eompc | offset-free-mpc
    model: ModelSpec = field(default_factory=ModelSpec)
    settings: ControllerSettings = field(default_factory=_default_settings, metadata=INLINE)
    # Keys that differ for one controller kind, e.g. [controller.by_kind.offset-free-eompc] n_min = 4:
    # each baseline may get its own tuning. Checked on load; see Scenario.controller_for.
    by_kind: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class MoveRequest:
    """[[moves]]: one move, as the controller's ``Move`` once the run starts."""

    time: float  # when the move is requested [s]
    target: float  # target position [m]
    motion_time: float  # requested motion time [s]


@dataclass(frozen=True)
class Noise:
    std: float = 0.5e-6  # measurement noise standard deviation [m]
    seed: int = 1


@dataclass(frozen=True)
class Logs:
    rrd: bool = True
    mcap: bool = True
    dir: str = "logs"  # relative to the working directory


@dataclass(frozen=True)
class SummarySpec:
    """[summary]: how the run's figures are computed."""

    settle_band: float = 2e-6  # |error| below which a move counts as settled [m]
    rms_window: float = 0.5  # RMS error over the last this many seconds [s]


@dataclass(frozen=True)
class Scenario:
    name: str
    duration: float  # simulated time [s]
    description: str = ""
    # Seconds the controller servos at the start position before t = 0 (servo enabled, no move), the
    # plant and the controller carried over into the run; a whole number of samples, 0 = none.
    settle_before: float = 0.0
    plant: PlantSpec = field(default_factory=PlantSpec)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    moves: list[MoveRequest] = field(default_factory=list)
    noise: Noise = field(default_factory=Noise)
    logs: Logs = field(default_factory=Logs)
    summary: SummarySpec = field(default_factory=SummarySpec)
    # The TOML text it was read from (recorded in the logs).
    source: str = field(default="", metadata=FILLED_BY_LOADER)
    # Folder of the scenario file: relative FMU paths resolve there.
    base_dir: Path | None = field(default=None, metadata=FILLED_BY_LOADER)
    # The controller per kind, with its [controller.by_kind.KIND] keys applied.
    tuned: dict[str, ControllerSpec] = field(default_factory=dict, metadata=FILLED_BY_LOADER)
    # The error, naming its key and line, that the [controller] settings give as another kind than
    # the scenario's (a run may choose any kind): raised when a run of that kind starts.
    kind_errors: dict[str, str] = field(default_factory=dict, metadata=FILLED_BY_LOADER)

    def controller_for(self, kind: str | None = None) -> ControllerSpec:
        """The controller for `kind` (default: the scenario's), with its by_kind keys applied."""
        kind = kind or self.controller.kind
        return replace(self.tuned.get(kind, self.controller), kind=kind)

    @property
    def builtin_plant(self) -> str | None:
        fmu = self.plant.fmu
        return fmu[len(BUILTIN_FMU_PREFIX) :] if fmu.startswith(BUILTIN_FMU_PREFIX) else None

    def fmu_path(self) -> Path:
        """Path of a user FMU (relative paths resolve against the scenario file's folder)."""
        path = Path(self.plant.fmu).expanduser()
        return path if path.is_absolute() or self.base_dir is None else self.base_dir / path
