//! Retargeting: the human dance onto the robot's joints, within angle and speed limits (owner: issue 5).
