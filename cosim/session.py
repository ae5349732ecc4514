"""Plants and controllers kept between the runs of one process (sweeps): `Session`."""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import TYPE_CHECKING, Any

import controller as ctl
from cosim import fmu as fmu_mod
from cosim.scenario import Scenario

if TYPE_CHECKING:
    from cosim.master import RunResult


class Session:
    """Plants and controllers kept between the runs of one process, for sweeps: each FMU is extracted
    and loaded once and reset for every run (no library reloads), each controller prepared once per
    settings and reset by the run. Runs in one session are sequential. Use as a context manager."""

    def __init__(self) -> None:
        self._plants: dict[tuple[str, fmu_mod.Mapping], fmu_mod.Plant] = {}
        self._controllers: dict[bytes, ctl.Controller] = {}

    def plant(
        self, path: Path, mapping: fmu_mod.Mapping, parameters: dict[str, Any], *, start_time: float = 0.0
    ) -> fmu_mod.Plant:
        key = (str(Path(path).resolve()), mapping)
        plant = self._plants.get(key)
        if plant is None:
            plant = self._plants[key] = fmu_mod.Plant(path, mapping, parameters, start_time=start_time)
        else:
            plant.reset(parameters, start_time=start_time)
        return plant

    def controller(self, scenario: Scenario, kind: str) -> ctl.Controller:
        # The controller's kind, model and settings are plain data (numpy arrays, where the Python API
        # put them, included): their pickle identifies them, where a repr would round arrays.
        from cosim import master

        key = pickle.dumps(scenario.controller_for(kind))
        controller = self._controllers.get(key)
        if controller is None:
            controller = self._controllers[key] = master.build_controller(scenario, kind)
        return controller

    def run(self, scenario: Scenario, **options: Any) -> RunResult:
        from cosim import master

        return master.run(scenario, session=self, **options)

    def close(self) -> None:
        plants, self._plants = self._plants, {}
        for plant in plants.values():
            plant.close()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
