"""A small, real stage for testing the artifact store and runner (registered as ``toy`` in tests)."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import zarr

from graspforge.artifacts.base import versioned, write_table
from graspforge.stages.base import FinalizeResult, Stage
from graspforge.store.workspace import UnitRecord

TOY_TABLE = versioned("toy_values", 1, [pa.field("unit", pa.string()), pa.field("value", pa.float64())])


@dataclass
class ToyConfig:
    n_units: int = 4
    values: int = 50
    seed: int = 0
    sleep_s: float = field(default=0.0, metadata={"identity": False})
    #: Test hook: the first worker to run unit u001 while this file is absent creates it and dies.
    crash_once_file: str | None = field(default=None, metadata={"identity": False})
    upstream: str | None = None


class ToyStage(Stage):
    """Write random values, one table per unit (a test stage)."""

    name = "toy"
    schema_version = 1
    config_type = ToyConfig
    shardable = True

    def input_refs(self, config: ToyConfig) -> dict[str, str]:
        return {"upstream": config.upstream} if config.upstream else {}

    def units(self, config: ToyConfig, inputs: Any) -> list[str]:
        return [f"u{i:03d}" for i in range(config.n_units)]

    def run_unit(self, config: ToyConfig, inputs: Any, unit: str, seed: np.random.SeedSequence, out: Path) -> dict:
        if config.crash_once_file and unit == "u001" and not os.path.exists(config.crash_once_file):
            Path(config.crash_once_file).write_text("crashed")
            os._exit(17)  # a worker killed mid-unit
        values = np.random.default_rng(seed).random(config.values)
        write_table(out / "values" / f"{unit}.parquet", {"unit": [unit] * len(values), "value": values}, TOY_TABLE)
        arr = zarr.create_array(store=str(out / "data.zarr" / unit), shape=values.shape, dtype="float64",
                                chunks=(16,), overwrite=True)
        arr[:] = values
        time.sleep(config.sleep_s)
        if os.environ.get("TOY_RUN_LOG"):  # lets tests count how often each unit ran
            with open(os.environ["TOY_RUN_LOG"], "a") as f:
                f.write(unit + "\n")
        return {"sum": float(values.sum()), "n": len(values)}

    def finalize(self, config: ToyConfig, inputs: Any, units: dict[str, UnitRecord], out: Path) -> FinalizeResult:
        zarr.open_group(str(out / "data.zarr"), mode="a")
        total = sum(r.result["n"] for r in units.values())
        return FinalizeResult(counts={"units": len(units), "values": total},
                              summary={"sum": sum(r.result["sum"] for r in units.values())})
