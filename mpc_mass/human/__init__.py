"""The human: a capsule body per ISO/TS 15066 region, scripted and recorded motions, perception, the sensor.

Frames and units
----------------
SI units, radians. The world frame has the robot base at its origin, z up; the
floor is z = 0. A human's *body frame* has its origin on the floor between the
feet, z up, x forward (where the person faces), y to the person's left. A human
*pose* is ``(x, y, yaw)``: the body-frame origin in world coordinates and the
angle (rad) of the body x axis from the world x axis about z; yaw is reported
wrapped to [-pi, pi). All motion distances (circle radius, approach distances,
random-walk bounds) are horizontal distances of the body-frame origin from the
world origin.

Modules
-------
`body` (`HumanBody`, `REGIONS`), `motions` (`Circle`, `Approach`, `RandomWalk`,
`make_motion`, the `Motion` protocol), `shared_work` (`StandAndReach`, `WalkPast`:
articulated), `skeleton` (`Skeleton`: the capsules posed from named keypoints or
limb angles; `KEYPOINTS`, `REQUIRED_KEYPOINTS`, `OPTIONAL_KEYPOINTS`, `CHAINS`),
`recordings` (`Recorded`, .npz/.csv files, `RecordingError`), `bvh` (`read_bvh`: BVH motion capture as a
keypoint recording; `make_motion("recorded", path=...)` loads .npz, .csv and .bvh alike),
`perception` (`perceive`, `perceive_points`, `Perception`,
`PerceivedHuman`), `sensor` (`Sensor`), `posing` (`body_at`: the true human's
capsules at t, limbs posed for articulated motions; `end_velocities`: the world
velocities of every capsule's end points). The capsules themselves (`Capsule`,
`CapsuleSet`) and their closest-point routines are in `mpc_mass.model.capsules`, shared
with the robot's link capsules. Every public name is re-exported here.
"""

from mpc_mass.human.body import REFERENCE_HEIGHT, REGIONS, HumanBody
from mpc_mass.human.bvh import DEFAULT_JOINT_MAP, read_bvh
from mpc_mass.human.common import Pose
from mpc_mass.human.motions import Approach, Circle, Motion, RandomWalk, load_recording, make_motion
from mpc_mass.human.perception import (
    BACKENDS,
    UNKNOWN_REGION,
    PerceivedHuman,
    Perception,
    RobotShape,
    perceive,
    perceive_points,
)
from mpc_mass.human.posing import (
    body_and_velocities,
    body_at,
    end_velocities,
    human_point_velocity,
    is_articulated,
    point_velocity,
)
from mpc_mass.human.recordings import Recorded, RecordingError, save_recording
from mpc_mass.human.sensor import Sensor
from mpc_mass.human.shared_work import StandAndReach, WalkPast, reach_toward
from mpc_mass.human.skeleton import CHAINS, KEYPOINTS, OPTIONAL_KEYPOINTS, REQUIRED_KEYPOINTS, Skeleton
from mpc_mass.model.capsules import Capsule, CapsuleSet, Vec3

__all__ = [
    "CHAINS", "DEFAULT_JOINT_MAP", "KEYPOINTS", "OPTIONAL_KEYPOINTS", "REQUIRED_KEYPOINTS", "Skeleton",
    "StandAndReach", "WalkPast",
    "Approach", "BACKENDS", "Capsule", "CapsuleSet", "Circle", "HumanBody", "Motion", "PerceivedHuman", "Perception",
    "Pose", "REFERENCE_HEIGHT", "REGIONS", "RandomWalk", "Recorded", "RecordingError", "RobotShape", "Sensor",
    "UNKNOWN_REGION", "Vec3", "body_and_velocities", "body_at", "end_velocities", "human_point_velocity",
    "is_articulated", "load_recording", "make_motion",
    "perceive", "perceive_points", "point_velocity", "reach_toward", "read_bvh", "save_recording",
]
