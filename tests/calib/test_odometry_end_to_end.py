"""``calib estimate`` on simulated logs whose wheels come only from a controller's odometry.

Each log is written here by hand (rosbags for ROS 1 bags, mcap for MCAP files): the heading
reference as our writer writes it (``sensor_msgs/Imu`` on ``/imu/data``, or
``geometry_msgs/PoseStamped`` on ``/mocap/pose``) and, instead of the wheel JointState, a
``nav_msgs/Odometry`` topic ``/diff_drive_controller/odom`` whose twist is what a
``diff_drive_controller`` with a given geometry computes from the simulated encoder
increments, written independently of the code under test (:func:`controller_twist`):

    v = r (m_L dphi_L + m_R dphi_R) / (2 dt),   w = r (m_R dphi_R - m_L dphi_L) / (s m_s dt)

at 50 Hz (every other 100 Hz control sample), one message per cycle (rolling window 1).
The truth is the simulator's: wheel diameters ``replay.scenarios.true_diameters(1.004)``
(ratio d_R / d_L = 1.004 of the raw encoders; the estimate is absolute, so the controller's
radius multipliers do not enter it) and the plant's wheelbase 0.52 m.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.writer import Writer as McapWriter
from rosbags.rosbag1 import Writer as BagWriter
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from calib.job import EstimateJob, EstimateOutcome, run_estimate
from calib.robot_config import RobotOptions
from calib.simulation import simulate_scenario, write_simulated_log
from formats.msgdefs import typestore
from replay.path import arc, straight
from replay.scenarios import wall_config
from replay.sensors import ImuConfig, PoseReferenceConfig
from replay.simulator import OrientationSource, SimResult, simulate
from replay.steering import SteeringConfig

runner = CliRunner()

RATIO = 1.004
TRUE_WHEELBASE = 0.52  # m, replay.plant.PlantConfig's default
ODOM = "/diff_drive_controller/odom"
ODOM_EVERY = 2  # control samples (100 Hz) per odometry message: 50 Hz


@dataclass(frozen=True)
class Controller:
    """A diff_drive_controller's geometry (its YAML keys)."""

    separation: float = 0.52 / 1.5  # wheel_separation (m)
    separation_multiplier: float = 1.5
    radius: float = 0.076  # wheel_radius (m)
    left: float = 1.0  # left_wheel_radius_multiplier
    right: float = 1.002  # right_wheel_radius_multiplier
    window: int = 1  # velocity_rolling_window_size (cycles)

    def ros1_yaml(self) -> str:
        """The controller's parameters as a ROS 1 YAML."""
        return (
            "diff_drive_controller:\n"
            "  type: diff_drive_controller/DiffDriveController\n"
            "  left_wheel: left_wheel_joint\n"
            "  right_wheel: right_wheel_joint\n"
            f"  wheel_separation: {self.separation!r}\n"
            f"  wheel_separation_multiplier: {self.separation_multiplier!r}\n"
            f"  wheel_radius: {self.radius!r}\n"
            f"  left_wheel_radius_multiplier: {self.left!r}\n"
            f"  right_wheel_radius_multiplier: {self.right!r}\n"
        )

    def robot_file(self) -> str:
        """The same geometry as a robot file with the ROS names."""
        return (
            f"wheel_separation: {self.separation!r}\n"
            f"wheel_separation_multiplier: {self.separation_multiplier!r}\n"
            f"wheel_radius: {self.radius!r}\n"
            f"left_wheel_radius_multiplier: {self.left!r}\n"
            f"right_wheel_radius_multiplier: {self.right!r}\n"
            "encoder_counts_per_rev: 1048576\n"
        )


def controller_twist(
    time_s: np.ndarray, angles: np.ndarray, c: Controller
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stamps (ns), v (m/s) and w (rad/s) a diff_drive_controller publishes.

    One message per control cycle (50 Hz here) from the encoder increments: the mean of the
    last ``c.window`` cycles' twists (``velocity_rolling_window_size``); the first message
    (no increment before it) has a zero twist.
    """
    dphi = np.diff(angles, axis=0)
    dt = np.diff(time_s)
    left = c.radius * c.left * dphi[:, 0]
    right = c.radius * c.right * dphi[:, 1]
    v = (left + right) / (2.0 * dt)
    w = (right - left) / (c.separation * c.separation_multiplier * dt)
    stamps = np.round(time_s * 1e9).astype(np.int64)
    return stamps, rolling_mean(v, c.window), rolling_mean(w, c.window)


def rolling_mean(per_cycle: np.ndarray, window: int) -> np.ndarray:
    """The published values: 0 first, then the mean of the last ``window`` cycles' values."""
    total = np.concatenate([[0.0], np.cumsum(per_cycle)])
    end = np.arange(1, per_cycle.size + 1)
    start = np.maximum(end - window, 0)
    return np.concatenate([[0.0], (total[end] - total[start]) / (end - start)])


def sim_legs(seed: int, *, imu: bool = True) -> SimResult:
    """The ``legs`` scenario (straights, half turns in place, stops) with an IMU or poses."""
    sensors: dict[str, Any] = (
        {"imu": ImuConfig(gyro_bias=0.01)} if imu else {"pose_reference": PoseReferenceConfig()}
    )
    return simulate_scenario("legs", ratio=RATIO, seed=seed, **sensors).runs.main


def _events(sim: SimResult, c: Controller, store: Any) -> list[tuple[int, str, str, Any]]:
    """``(stamp, topic, msgtype, message)`` of the run in time order."""
    t = store.types
    rows = np.arange(0, sim.time.size, ODOM_EVERY)
    counts_per_rev = sim.config.drive.counts_per_rev
    angles = sim.counts[rows].astype(np.float64) * (2.0 * math.pi / counts_per_rev)
    stamps, v, w = controller_twist(sim.time[rows], angles, c)

    def header(stamp: int, frame: str) -> Any:
        time = t["builtin_interfaces/msg/Time"](sec=stamp // 10**9, nanosec=stamp % 10**9)
        fields = t["std_msgs/msg/Header"].__dataclass_fields__
        extra = {"seq": 0} if "seq" in fields else {}
        return t["std_msgs/msg/Header"](stamp=time, frame_id=frame, **extra)

    vec, quat = t["geometry_msgs/msg/Vector3"], t["geometry_msgs/msg/Quaternion"]
    pose_cls, point = t["geometry_msgs/msg/Pose"], t["geometry_msgs/msg/Point"]
    out: list[tuple[int, str, str, Any]] = []
    for stamp, speed, rate in zip(stamps.tolist(), v.tolist(), w.tolist(), strict=True):
        message = t["nav_msgs/msg/Odometry"](
            header=header(stamp, "odom"),
            child_frame_id="base_link",
            pose=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=pose_cls(
                    position=point(x=0.0, y=0.0, z=0.0), orientation=quat(x=0, y=0, z=0, w=1)
                ),
                covariance=np.zeros(36),
            ),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=t["geometry_msgs/msg/Twist"](
                    linear=vec(x=speed, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=rate)
                ),
                covariance=np.zeros(36),
            ),
        )
        out.append((stamp, ODOM, "nav_msgs/msg/Odometry", message))
    if sim.imu is not None:
        unknown, absent = np.zeros(9), np.zeros(9)
        absent[0] = -1.0
        imu = sim.imu
        for when, q, (wx, wy, wz) in zip(
            imu.time.tolist(), imu.orientation.tolist(), imu.angular_velocity.tolist(), strict=True
        ):
            stamp = round(when * 1e9)
            has = all(math.isfinite(x) for x in q)
            x, y, z, qw = q if has else (0.0, 0.0, 0.0, 0.0)
            message = t["sensor_msgs/msg/Imu"](
                header=header(stamp, "imu_link"),
                orientation=quat(x=x, y=y, z=z, w=qw),
                orientation_covariance=unknown if has else absent,
                angular_velocity=vec(x=wx, y=wy, z=wz),
                angular_velocity_covariance=unknown,
                linear_acceleration=vec(x=0.0, y=0.0, z=0.0),
                linear_acceleration_covariance=absent,
            )
            out.append((stamp, "/imu/data", "sensor_msgs/msg/Imu", message))
    if sim.reference is not None:
        ref = sim.reference
        for when, (x, y, yaw) in zip(ref.time.tolist(), ref.pose.tolist(), strict=True):
            stamp = round(when * 1e9)
            message = t["geometry_msgs/msg/PoseStamped"](
                header=header(stamp, "map"),
                pose=pose_cls(
                    position=point(x=x, y=y, z=0.0),
                    orientation=quat(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
                ),
            )
            out.append((stamp, "/mocap/pose", "geometry_msgs/msg/PoseStamped", message))
    out.sort(key=lambda e: e[0])
    return out


def write_bag(path: Path, sim: SimResult, c: Controller) -> Path:
    """The run as a ROS 1 bag (rosbags), odometry instead of JointState."""
    store = typestore(1)
    with BagWriter(path) as writer:
        connections: dict[str, Any] = {}
        for stamp, topic, msgtype, message in _events(sim, c, store):
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(connections[topic], stamp, store.serialize_ros1(message, msgtype))
    return path


def write_mcap(path: Path, sim: SimResult, c: Controller) -> Path:
    """The run as a bare MCAP file (mcap, ROS 2 CDR), odometry instead of JointState."""
    store = typestore(2)
    with path.open("wb") as stream:
        writer = McapWriter(stream)
        writer.start(profile="ros2", library="test")
        channels: dict[str, int] = {}
        for stamp, topic, msgtype, message in _events(sim, c, store):
            if topic not in channels:
                text, _ = store.generate_msgdef(msgtype, ros_version=2)
                schema = writer.register_schema(msgtype, "ros2msg", text.encode())
                channels[topic] = writer.register_channel(topic, "cdr", schema)
            data = bytes(store.serialize_cdr(message, msgtype))
            writer.add_message(channels[topic], stamp, data, stamp)
        writer.finish()
    return path


def estimate(log: Path, **options: Any) -> EstimateOutcome:
    """``run_estimate`` of ``log`` with the given robot options."""
    return run_estimate(EstimateJob(log=log, robot=RobotOptions(**options)))


ANY_VERDICT = (ExitCode.OK, ExitCode.NOT_CONVERGED)
"""Exit codes of an estimate that was made, converged or not."""


def cli_estimate(
    log: Path, *args: str, code: int | tuple[int, ...] = ExitCode.OK
) -> dict[str, Any]:
    """``calib estimate LOG ARGS --json``: the JSON (the exit code checked)."""
    result = runner.invoke(app, ["estimate", str(log), *args, "--json"])
    assert result.exit_code in (code if isinstance(code, tuple) else (code,)), result.output
    doc: dict[str, Any] = json.loads(result.stdout)
    return doc


def controller_yaml(folder: Path, c: Controller) -> Path:
    path = folder / "controller.yaml"
    path.write_text(c.ros1_yaml())
    return path


def closed_form_ratio(ratio: float, k: float) -> float:
    """The ratio estimated when the rebuilt wheel difference is ``k`` times the true one.

    Multipliers 1: with ``delta = (q - 1) / (q + 1)`` the true heading change per step is
    ``(D + delta S) / b`` (``D``, ``S`` the nominal wheel travel difference and sum); rebuilt
    with a separation ``k`` times the controller's, ``D' = k D`` and ``S' = S``, so the
    heading is ``(D' + k delta S') / (k b)``: the fit finds the wheelbase ``k b`` and the
    imbalance ``k delta``.
    """
    delta = k * (ratio - 1.0) / (ratio + 1.0)
    return (1.0 + delta) / (1.0 - delta)


def covers(interval: Any, truth: float) -> bool:
    return interval is not None and None not in interval and interval[0] <= truth <= interval[1]


@pytest.fixture(scope="module")
def legs_imu() -> Any:
    """The legs scenario with a biased gyro (seed 1) and its report."""
    return simulate_scenario("legs", ratio=RATIO, seed=1, imu=ImuConfig(gyro_bias=0.01))


def test_bag_with_imu_and_odometry_recovers_the_ratio_like_the_joint_states(tmp_path, legs_imu):
    c = Controller()
    sim = legs_imu.runs.main
    bag = write_bag(tmp_path / "legs_odom.bag", sim, c)
    doc = cli_estimate(bag, "--controller-yaml", str(controller_yaml(tmp_path, c)))
    assert doc["converged"] is True, doc["reason"]
    assert doc["wheel_source"] == "odometry"
    assert doc["geometry_source"] == "controller-yaml"
    assert doc["sensors"] == ["imu"]
    assert covers(doc["ci95"], RATIO)
    assert abs(doc["ratio"] - RATIO) < 3 * doc["sigma"]
    assert abs(doc["wheelbase"] - TRUE_WHEELBASE) < 0.01
    new = doc["controller_multipliers"]
    assert new["right"] / new["left"] == pytest.approx(doc["ratio"], rel=1e-12)
    assert (new["left"] + new["right"]) / 2 == pytest.approx((c.left + c.right) / 2, rel=1e-12)
    assert new["separation"] == c.separation_multiplier
    # The same run with its wheel JointState (our writer, 100 Hz, the simulator's encoders).
    log, robot = write_simulated_log(legs_imu, tmp_path / "legs_js.mcap", fmt="mcap")
    assert robot is not None
    joints = estimate(log, robot_file=robot).summary()
    assert joints["wheel_source"] == "joint_states"
    assert joints["sigma"] / 3 < doc["sigma"] < 3 * joints["sigma"]


def test_mcap_with_pose_reference_and_odometry_recovers_the_ratio(tmp_path):
    c = Controller()
    log = write_mcap(tmp_path / "legs_pose.mcap", sim_legs(2, imu=False), c)
    outcome = estimate(log, controller_yaml=controller_yaml(tmp_path, c))
    doc = outcome.summary()
    assert outcome.converged, doc["reason"]
    assert doc["wheel_source"] == "odometry"
    assert doc["sensors"] == ["pose"]
    assert covers(doc["ci95"], RATIO)
    assert abs(doc["ratio"] - RATIO) < 3 * doc["sigma"]


@pytest.mark.slow
def test_interval_covers_the_truth_over_ten_seeds(tmp_path):
    c = Controller()
    yaml = controller_yaml(tmp_path, c)
    hits = 0
    for seed in range(10, 20):
        bag = write_bag(tmp_path / f"legs_{seed}.bag", sim_legs(seed), c)
        doc = estimate(bag, controller_yaml=yaml).summary()
        assert doc["converged"] is True, (seed, doc["reason"])
        hits += covers(doc["ci95"], RATIO)
    assert hits >= 8


def test_controller_that_ran_with_the_wrong_separation_multiplier_is_refused(tmp_path, legs_imu):
    # The controller ran with multiplier 1.0 where this robot needs 1.5: its odometry turns
    # 1.5 times as fast as the robot, and the IMU tells.
    c = Controller(separation_multiplier=1.0)
    bag = write_bag(tmp_path / "wrong.bag", legs_imu.runs.main, c)
    doc = cli_estimate(
        bag, "--controller-yaml", str(controller_yaml(tmp_path, c)), code=ExitCode.NOT_CONVERGED
    )
    assert doc["converged"] is False
    assert doc["failed_test"] == "odometry_separation"
    assert "wheel_separation_multiplier" in doc["reason"]
    assert doc["wheelbase"] / (c.separation * c.separation_multiplier) == pytest.approx(
        1.5, rel=0.02
    )


def test_a_wrong_multiplier_in_the_yaml_alone_cannot_be_told_and_scales_the_estimate(
    tmp_path, legs_imu
):
    # The controller ran right (1.5); the YAML given to calib says 1.0. The rebuilt wheel
    # difference is 1/1.5 of the true one, and the fitted wheelbase 1/1.5 of the true one
    # too, which is the separation the YAML claims: nothing in the log shows the mistake
    # (README, "Wheels from nav_msgs/Odometry", limits); the ratio's distance from 1 shrinks.
    right = Controller(right=1.0)
    bag = write_bag(tmp_path / "right.bag", legs_imu.runs.main, right)
    told = replace(right, separation_multiplier=1.0)
    doc = cli_estimate(bag, "--controller-yaml", str(controller_yaml(tmp_path, told)))
    assert doc["converged"] is True
    expected = closed_form_ratio(RATIO, 1.0 / 1.5)
    assert abs(doc["ratio"] - expected) < 3 * doc["sigma"]
    assert not covers(doc["ci95"], RATIO)
    assert doc["wheelbase"] == pytest.approx(TRUE_WHEELBASE / 1.5, rel=0.02)


def test_odometry_wheels_without_any_geometry_are_refused_exit_4(tmp_path, legs_imu):
    bag = write_bag(tmp_path / "bare.bag", legs_imu.runs.main, Controller())
    doc = cli_estimate(bag, code=ExitCode.NOT_CONVERGED)
    assert doc["geometry_source"] == "defaults"
    assert doc["wheel_source"] == "odometry"
    assert doc["converged"] is False
    assert doc["failed_test"] == "odometry_geometry"


def test_a_robot_file_with_the_controller_geometry_gives_the_same_estimate(tmp_path, legs_imu):
    c = Controller()
    bag = write_bag(tmp_path / "legs.bag", legs_imu.runs.main, c)
    robot = tmp_path / "robot.yaml"
    robot.write_text(c.robot_file())
    by_file = cli_estimate(bag, "--robot", str(robot))
    by_yaml = cli_estimate(bag, "--controller-yaml", str(controller_yaml(tmp_path, c)))
    assert by_file["geometry_source"] == "robot-file"
    assert by_file["converged"] is True
    for key in ("ratio", "sigma", "wheelbase"):
        assert by_file[key] == pytest.approx(by_yaml[key], rel=1e-9), key
    assert by_file["ci95"] == pytest.approx(by_yaml["ci95"], rel=1e-9)
    assert by_file["controller_multipliers"] == pytest.approx(by_yaml["controller_multipliers"])


def test_wall_follower_steering_corrections_keep_the_ratio(tmp_path):
    # A 40 m wall run whose outer loop steers for 1.5 s every 10 s; a pose reference.
    c = Controller()
    sim = simulate_scenario(
        "wall",
        ratio=RATIO,
        seed=4,
        adapt=False,
        distance=40,
        steering=SteeringConfig(every=10, duration=1.5),
        pose_reference=PoseReferenceConfig(),
    ).runs.main
    log = write_mcap(tmp_path / "steered.mcap", sim, c)
    doc = estimate(log, controller_yaml=controller_yaml(tmp_path, c)).summary()
    assert doc["converged"] is True, doc["reason"]
    assert doc["wheel_source"] == "odometry"
    assert covers(doc["ci95"], RATIO)
    assert abs(doc["ratio"] - RATIO) < 3 * doc["sigma"]


def test_sinusoidal_heading_keeps_the_ratio(tmp_path):
    # Left and right arcs of 4 m radius, 0.25 rad each, at two speeds: the heading swings
    # continuously; an IMU with orientation.
    config = replace(
        wall_config(RATIO, adapt=False),
        orientation_source=OrientationSource.NONE,
        imu=ImuConfig(orientation=True),
    )
    path = [straight(1.0, 0.3)]
    path += [arc(4.0, 0.25 * (-1) ** i, 0.3 if i % 4 < 2 else 0.2) for i in range(8)]
    c = Controller()
    bag = write_bag(tmp_path / "swing.bag", simulate(config, tuple(path), 5), c)
    doc = cli_estimate(bag, "--controller-yaml", str(controller_yaml(tmp_path, c)))
    assert doc["converged"] is True, doc["reason"]
    assert doc["wheel_source"] == "odometry"
    assert covers(doc["ci95"], RATIO)
    assert abs(doc["ratio"] - RATIO) < 3 * doc["sigma"]
    assert abs(doc["wheelbase"] - TRUE_WHEELBASE) < 0.01


def test_a_rolling_window_keeps_the_interval_honest(tmp_path, legs_imu):
    # diff_drive_controller's default velocity_rolling_window_size is 10 cycles: the rebuilt
    # angles are averaged over 0.2 s and 90 ms late. Whatever the verdict, the interval
    # given must still hold the truth.
    c = Controller(window=10)
    bag = write_bag(tmp_path / "rolling.bag", legs_imu.runs.main, c)
    yaml = controller_yaml(tmp_path, c)
    doc = cli_estimate(bag, "--controller-yaml", str(yaml), code=ANY_VERDICT)
    assert doc["wheel_source"] == "odometry"
    assert covers(doc["ci95"], RATIO)


@pytest.mark.xfail(
    strict=True,
    reason="the lag of a rolling-window twist ((W - 1)/2 cycles) is not modelled: with the "
    "default window of 10 cycles at 50 Hz the interval is ~50 times that of the per-cycle "
    "twist of the same run (refused interval_width) and the ratio is ~5e-4 high on every seed",
)
def test_a_rolling_window_estimate_is_as_good_as_the_per_cycle_one(tmp_path, legs_imu):
    sim = legs_imu.runs.main
    per_cycle, rolling = Controller(), Controller(window=10)
    yaml = controller_yaml(tmp_path, rolling)  # the window is not a YAML key read here
    base = estimate(write_bag(tmp_path / "cycle.bag", sim, per_cycle), controller_yaml=yaml)
    doc = estimate(write_bag(tmp_path / "rolling.bag", sim, rolling), controller_yaml=yaml)
    first, second = base.summary(), doc.summary()
    assert doc.converged, second["reason"]
    assert second["sigma"] < 3 * first["sigma"]
    assert abs(second["ratio"] - RATIO) < 3 * first["sigma"]
