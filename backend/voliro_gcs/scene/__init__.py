"""The live 3D view (viser) of the vehicle."""

from voliro_gcs.scene.gate import ViewAccess
from voliro_gcs.scene.geometry import SceneInput, VehicleGeometry, scene_input_from_state
from voliro_gcs.scene.view import VehicleScene

__all__ = [
    "SceneInput",
    "VehicleGeometry",
    "VehicleScene",
    "ViewAccess",
    "scene_input_from_state",
]
