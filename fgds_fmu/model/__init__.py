"""PSM joints 1-3: kinematics, nominal rigid-body model and the true plant."""
from .kinematics import EFFORT_MAX, JOINT_NAMES, LIMITS, Q_MAX, Q_MIN, tip_jacobian, tip_position
from .parameters import NOMINAL_INERTIA, TRUE_INERTIA
from .plant import PlantParams, PSMPlant
from .rigid_body import RigidBodyModel


def nominal_model() -> RigidBodyModel:
    """The controllers' model: :data:`NOMINAL_INERTIA` (Fontanelli 2017 insertion, CAD masses)."""
    return RigidBodyModel(NOMINAL_INERTIA)


__all__ = ["EFFORT_MAX", "JOINT_NAMES", "LIMITS", "Q_MAX", "Q_MIN", "NOMINAL_INERTIA", "TRUE_INERTIA",
           "PlantParams", "PSMPlant", "RigidBodyModel", "nominal_model", "tip_jacobian", "tip_position"]
