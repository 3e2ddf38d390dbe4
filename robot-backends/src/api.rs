//! The backend-neutral vocabulary, defined in `mantis-robot` and re-exported here so the
//! backend's users name it as `mantis_backends::api::…`.

pub use mantis_robot::{
    BaseKind, BasePose, ControllerReport, EndEffectorInfo, Fault, Frame, GeomInfo, GeomShape,
    GripperState, IkReport, Image, ImageKind, JointController, JointInfo, JointKind, MarkerInfo,
    MarkerNoise, MarkerObservation, ObjectInfo, ObjectState, Pose, RobotDescription, RobotState,
    SensorInfo, SensorKind, SimFailure, TactileArray, Wrench,
};
