"""Pure numerics of the crawler: clamping, traction, rotational dynamics, sensors, surfaces (batched)."""

from .clamping import ClampGeometry, normal_forces_n
from .params import PlantParams, plant_params
from .plant import CrawlerPlant, PlantOutput, PlantState
from .sensors import SensorModel, SensorReading, SensorSpec
from .surface import SurfaceSchedule
from .traction import MagicFormula, slip_ratio, smooth_slip, traction_force_n

__all__ = [
    "ClampGeometry",
    "CrawlerPlant",
    "MagicFormula",
    "PlantOutput",
    "PlantParams",
    "PlantState",
    "SensorModel",
    "SensorReading",
    "SensorSpec",
    "SurfaceSchedule",
    "normal_forces_n",
    "plant_params",
    "slip_ratio",
    "smooth_slip",
    "traction_force_n",
]
