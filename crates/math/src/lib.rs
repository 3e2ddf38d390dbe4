//! SE(3), rotations and serial kinematic chains: forward kinematics, Jacobians, inverse kinematics. Pure math.
