"""read_log: every format gives the logged values in the robot's joint order; every bad input is
refused with a LogFileError (a ParameterError) naming the file, the column or joint, and what to do."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

import pidrobust
from pidrobust.exceptions import DimensionError, LogFileError, ParameterError
from pidrobust.io.logs import JointLog, read_log
from tests.identify.panda_data import panda_log

RATE = 500.0


@pytest.fixture(scope="module")
def panda7():
    return pidrobust.load_robot("panda", lock_fingers=True)


def motion(robot, n=1500, rate=RATE):
    """A smooth motion about the middle of the joint ranges: t [s], q [rad], v [rad/s], tau [N m]."""
    nv = robot.nv
    lo, hi = np.clip(robot.lower_position_limit, -3, 3), np.clip(robot.upper_position_limit, -3, 3)
    t = np.arange(n) / rate
    w = 2 * np.pi * (0.3 + 0.1 * np.arange(nv))
    q = 0.5 * (lo + hi) + 0.2 * (hi - lo) * np.sin(np.outer(t, w) + np.arange(nv))
    v = 0.2 * (hi - lo) * w * np.cos(np.outer(t, w) + np.arange(nv))
    tau = 5.0 * np.sin(np.outer(t, w)) + np.arange(nv)
    return t, q, v, tau


def write_csv(path, header, table):
    lines = [",".join(header)] if header else []
    lines += [",".join(repr(float(x)) for x in row) for row in table]
    path.write_text("\n".join(lines) + "\n")
    return path


def assert_log(log: JointLog, robot, t, q, v, tau):
    assert log.joint_names == tuple(robot.joint_names)
    np.testing.assert_allclose(log.t, t - t[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.q, q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.tau, tau, rtol=0, atol=1e-12)
    if v is None:
        assert log.v is None
    else:
        np.testing.assert_allclose(log.v, v, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- CSV
def test_csv_header_mixed_spellings_any_order_matched_by_name(ur5, tmp_path):
    """Header cells q_<joint>, <joint>_vel, effort.<joint> in a shuffled order give the robot's order."""
    t, q, v, tau = motion(ur5)
    names = ur5.joint_names
    order = [3, 0, 5, 1, 4, 2]
    header = ["time"] + [f"q_{names[j]}" for j in order] + [f"{names[j]}_vel" for j in order]
    header += [f"effort.{names[j]}" for j in order] + ["comment_column"]
    table = np.column_stack([t + 7.0, q[:, order], v[:, order], tau[:, order], np.zeros_like(t)])
    log = read_log(write_csv(tmp_path / "log.csv", header, table), robot=ur5)
    assert_log(log, ur5, t, q, v, tau)
    assert any("reordered" in n for n in log.notes) and any("comment_column" in n for n in log.notes)
    assert any("shifted by -7" in n for n in log.notes)
    assert log.sha256 == hashlib.sha256((tmp_path / "log.csv").read_bytes()).hexdigest()


def test_csv_numbered_columns_are_in_the_robot_order(ur5, tmp_path):
    """t, q1..q6, dq1..dq6, tau1..tau6 (1-based numbering): the robot's joint order; t_ms is in ms."""
    t, q, v, tau = motion(ur5)
    header = ["t_ms"] + [f"{w}{j + 1}" for w in ("q", "dq", "tau") for j in range(6)]
    log = read_log(write_csv(tmp_path / "n.csv", header, np.column_stack([1e3 * t, q, v, tau])), robot=ur5)
    assert_log(log, ur5, t, q, v, tau)
    assert any("numbered" in n for n in log.notes)


def test_csv_without_header_by_layout(ur5, tmp_path):
    """A headerless table read by the layout 't,q:6,dq:6,tau:6' or 't,skip,q,tau' (counts from the robot)."""
    t, q, v, tau = motion(ur5)
    path = write_csv(tmp_path / "plain.csv", None, np.column_stack([t, q, v, tau]))
    assert_log(read_log(path, robot=ur5, columns="t,q:6,dq:6,tau:6"), ur5, t, q, v, tau)
    path2 = write_csv(tmp_path / "plain2.csv", None, np.column_stack([t, t, q, tau]))
    assert_log(read_log(path2, robot=ur5, columns="t,skip,q,tau"), ur5, t, q, None, tau)
    with pytest.raises(LogFileError, match="no header row.*columns='t,q:6,dq:6,tau:6'"):
        read_log(path, robot=ur5)
    with pytest.raises(LogFileError, match="describes 18 columns, the table has 19"):
        read_log(path, robot=ur5, columns="t,q:6,dq:6,tau:5")


def test_csv_columns_map_by_pattern_and_by_list(ur5, tmp_path):
    """columns='t=stamp,q=pos_{joint},tau=eff_{index}' and a dict of lists pick the columns named."""
    t, q, v, tau = motion(ur5)
    names = ur5.joint_names
    header = ["stamp"] + [f"pos_{n}" for n in names] + [f"eff_{j + 1}" for j in range(6)]
    path = write_csv(tmp_path / "m.csv", header, np.column_stack([t, q, tau]))
    assert_log(read_log(path, robot=ur5, columns="t=stamp,q=pos_{joint},tau=eff_{index}"), ur5, t, q, None, tau)
    given = {"t": "stamp", "q": [f"pos_{n}" for n in names], "effort": [f"eff_{j + 1}" for j in range(6)]}
    assert_log(read_log(path, robot=ur5, columns=given), ur5, t, q, None, tau)
    with pytest.raises(LogFileError, match="no column.*pos2_shoulder_pan_joint"):
        read_log(path, robot=ur5, columns="t=stamp,q=pos2_{joint},tau=eff_{index}")


def test_csv_without_robot_takes_the_header_names(ur5, tmp_path):
    """Without a robot the joints are the header's, in its order."""
    t, q, v, tau = motion(ur5)
    header = ["t"] + [f"position.j{j}" for j in range(6)] + [f"j{j}/torque" for j in range(6)]
    log = read_log(write_csv(tmp_path / "x.csv", header, np.column_stack([t, q, tau])))
    assert log.joint_names == tuple(f"j{j}" for j in range(6))
    np.testing.assert_array_equal(log.q, q)
    # a map without a robot: the joints of the first {joint} pattern, the others matched to them
    header = ["stamp"] + [f"pos-j{j}" for j in range(6)] + [f"eff_j{j}" for j in (5, 4, 3, 2, 1, 0)]
    path = write_csv(tmp_path / "y.csv", header, np.column_stack([t, q, tau[:, ::-1]]))
    log = read_log(path, columns="t=stamp,q=pos-{joint},tau=eff_{joint}")
    assert log.joint_names == tuple(f"j{j}" for j in range(6))
    np.testing.assert_array_equal(log.tau, tau)


# ----------------------------------------------------------------------------- npz and result files
def test_npz_with_and_without_joint_names(ur5, tmp_path):
    """An .npz of t, q, dq, tau (joint_names optional, any order) reads in the robot's order."""
    t, q, v, tau = motion(ur5)
    order = [5, 4, 3, 2, 1, 0]
    names = np.array([ur5.joint_names[j] for j in order])
    np.savez(tmp_path / "a.npz", t=t, q=q[:, order], dq=v[:, order], tau=tau[:, order], joint_names=names)
    assert_log(read_log(tmp_path / "a.npz", robot=ur5), ur5, t, q, v, tau)
    np.savez(tmp_path / "b.npz", time=t, position=q, effort=tau)
    assert_log(read_log(tmp_path / "b.npz", robot=ur5), ur5, t, q, None, tau)
    np.savez(tmp_path / "c.npz", stamp=t, positions=q, tau=tau)
    assert_log(read_log(tmp_path / "c.npz", robot=ur5, columns="t=stamp,q=positions"), ur5, t, q, None, tau)


def test_whitespace_table_and_joint_log_shapes(ur5, tmp_path):
    """A white-space separated table (the Panda's own .txt logs) reads by layout; a JointLog of
    mismatched shapes is refused."""
    t, q, v, tau = motion(ur5)
    np.savetxt(tmp_path / "log.txt", np.column_stack([t, q, v, tau]))
    assert_log(read_log(tmp_path / "log.txt", robot=ur5, columns="t,q:6,v:6,tau:6"), ur5, t, q, v, tau)
    with pytest.raises(DimensionError, match="JointLog"):
        JointLog(t, q, v[:, :5], tau, tuple(ur5.joint_names), "x", "")
    with pytest.raises(DimensionError, match="5 joint names"):
        JointLog(t, q, v, tau, tuple(ur5.joint_names[:5]), "x", "")


def test_result_file_is_a_log(ur5, tmp_path):
    """A simulated run saved by Result.save reads as its t, q, v and applied tau; so does its to_csv."""
    from pidrobust.model.trajectory import default_reference

    scenario = pidrobust.Scenario(
        ur5,
        pidrobust.make_controller("pd-gravity", nominal=ur5.copy(), Kp=400.0, Kd=40.0),
        default_reference(ur5, 0.2),
        duration=0.2,
    )
    result = pidrobust.simulate(scenario)
    path = result.save(tmp_path / "run.npz")
    log = read_log(path, robot=ur5)
    assert_log(log, ur5, np.asarray(result.t), result.q, result.v, result.tau)
    csv = read_log(result.to_csv(tmp_path / "run.csv"), robot=ur5)
    assert_log(csv, ur5, np.asarray(result.t), result.q, result.v, result.tau)


# ----------------------------------------------------------------------------- ROS 2 bags
def write_bag(
    folder, storage, names, t, q, v, tau, *, stamps=True, extra=None, topics=("/joint_states",), received=None
):
    """A rosbag2 folder of sensor_msgs/msg/JointState (each message on every topic of ``topics``),
    written with rosbags' own writer."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    JointState, Header = store.types["sensor_msgs/msg/JointState"], store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    with Writer(folder, version=9, storage_plugin=plugin) as writer:
        conns = [writer.add_connection(topic, JointState.__msgtype__, typestore=store) for topic in topics]
        conn = conns[0]
        for i in range(len(t)):
            ns = 1_700_000_000_000_000_000 + round(t[i] * 1e9)
            recorded = ns if received is None else 1_700_000_000_000_000_000 + round(received[i] * 1e9)
            stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9) if stamps else Time(sec=0, nanosec=0)
            msg = JointState(
                header=Header(stamp=stamp, frame_id=""),
                name=list(names),
                position=np.ascontiguousarray(q[i]),
                velocity=np.array([]) if v is None else np.ascontiguousarray(v[i]),
                effort=np.ascontiguousarray(tau[i]),
            )
            for each in conns:
                writer.write(each, recorded, store.serialize_cdr(msg, JointState.__msgtype__))
            if extra is not None:  # a gripper's own message between the arm's
                gripper = JointState(
                    header=Header(stamp=stamp, frame_id=""), name=[extra], position=np.zeros(1),
                    velocity=np.zeros(1), effort=np.zeros(1),
                )  # fmt: skip
                writer.write(conn, ns + 1, store.serialize_cdr(gripper, JointState.__msgtype__))
    return folder


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ros2_bag_joint_states_matched_by_name(panda7, tmp_path, storage):
    """A bag (both storage plugins) whose messages list the joints in another order, with a finger
    joint the robot has locked and a gripper's own messages, reads in the robot's order."""
    t, q, v, tau = motion(panda7, n=400)
    names = list(panda7.joint_names)
    order = [6, 2, 0, 1, 3, 5, 4]
    listed = [names[j] for j in order] + ["panda_finger_joint1"]

    def padded(x):
        return np.column_stack([x[:, order], np.zeros(len(x))])

    bag = write_bag(tmp_path / "bag", storage, listed, t, padded(q), padded(v), padded(tau), extra="gripper_joint")
    log = read_log(bag, robot=panda7)
    np.testing.assert_allclose(log.t, t - t[0], atol=1e-9)
    np.testing.assert_array_equal(log.q, q)
    np.testing.assert_array_equal(log.v, v)
    np.testing.assert_array_equal(log.tau, tau)
    assert any("400 messages on /joint_states skipped" in n for n in log.notes)
    assert any("left out: panda_finger_joint1" in n for n in log.notes)
    data = next(bag.glob("*.db3" if storage == "sqlite3" else "*.mcap"))
    again = read_log(data, robot=panda7)  # the storage file itself (a bare .mcap works alone too)
    np.testing.assert_array_equal(again.q, q)


def test_ros1_bag(ur5, tmp_path):
    """A ROS 1 .bag of JointState messages (written with rosbags' rosbag1 writer) reads the same way."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    t, q, v, tau = motion(ur5, n=100)
    store = get_typestore(Stores.ROS1_NOETIC)
    types = store.types
    JointState, Header, Time = (
        types[k] for k in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header", "builtin_interfaces/msg/Time")
    )
    with Writer(tmp_path / "arm.bag") as writer:
        conn = writer.add_connection("/joint_states", JointState.__msgtype__, typestore=store)
        for i in range(len(t)):
            ns = 1_600_000_000_000_000_000 + round(t[i] * 1e9)
            header = Header(seq=i, stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="")
            msg = JointState(header=header, name=list(ur5.joint_names), position=q[i].copy(), velocity=v[i].copy(),
                             effort=tau[i].copy())  # fmt: skip
            writer.write(conn, ns, store.serialize_ros1(msg, JointState.__msgtype__))
    log = read_log(tmp_path / "arm.bag", robot=ur5)
    np.testing.assert_allclose(log.t, t, atol=1e-9)
    np.testing.assert_array_equal(log.q, q)
    np.testing.assert_array_equal(log.tau, tau)


def test_ros2_bag_without_stamps_or_velocity(ur5, tmp_path):
    """Zero header stamps: the bag's receive time; empty velocity arrays: v is None."""
    t, q, v, tau = motion(ur5, n=200)
    log = read_log(write_bag(tmp_path / "b", "mcap", ur5.joint_names, t, q, None, tau, stamps=False), robot=ur5)
    assert log.v is None and any("receive time" in n for n in log.notes)
    np.testing.assert_allclose(log.t, t, atol=1e-9)
    swapped = np.arange(len(t))
    swapped[[50, 51]] = [51, 50]  # two messages recorded in the other order than their stamps say
    bag = write_bag(
        tmp_path / "s", "mcap", ur5.joint_names, t[swapped], q[swapped], v[swapped], tau[swapped], received=t
    )
    log = read_log(bag, robot=ur5)
    np.testing.assert_array_equal(log.q, q)
    assert any("2 messages recorded out of the order of their stamps: sorted" in n for n in log.notes)
    with pytest.raises(LogFileError, match="a bag names its fields.*'topic=<name>'"):
        read_log(bag, robot=ur5, columns="t,q:6,tau:6")


def test_ros2_bag_topics(ur5, tmp_path):
    """No JointState topic, or a robot joint no message names: refused, listing what is there."""
    t, q, v, tau = motion(ur5, n=50)
    bag = write_bag(tmp_path / "b", "sqlite3", [f"j{i}" for i in range(6)], t, q, v, tau)
    with pytest.raises(LogFileError, match=r"no message with all the robot's joints.*missing \['elbow_joint'"):
        read_log(bag, robot=ur5)
    with pytest.raises(LogFileError, match="no sensor_msgs/msg/JointState topic '/other'.*/joint_states"):
        read_log(bag, robot=ur5, columns="topic=/other")
    assert read_log(bag, columns="topic=/joint_states").joint_names == tuple(f"j{i}" for i in range(6))
    two = write_bag(
        tmp_path / "two", "mcap", ur5.joint_names, t, q, v, tau, topics=("/a/joint_states", "/b/joint_states")
    )
    with pytest.raises(LogFileError, match=r"2 JointState topics \['/a/joint_states', '/b/joint_states'\]; pick one"):
        read_log(two, robot=ur5)
    np.testing.assert_array_equal(read_log(two, robot=ur5, columns="topic=/b/joint_states").q, q)
    alone = tmp_path / "alone.db3"
    alone.write_bytes(next(bag.glob("*.db3")).read_bytes())
    with pytest.raises(LogFileError, match="alone.db3: a .db3 file without the bag's metadata.yaml"):
        read_log(alone, robot=ur5)


# ----------------------------------------------------------------------------- motor current
def test_current_times_drive_gains_is_torque(ur5, tmp_path):
    """tau = drive gain x current, per joint; current without gains is refused, naming the option."""
    t, q, v, tau = motion(ur5)
    gains = np.array([10.0, 12.0, 9.0, 3.0, 2.5, 2.0])
    header = ["t"] + [f"q_{n}" for n in ur5.joint_names] + [f"current_{n}" for n in ur5.joint_names]
    path = write_csv(tmp_path / "i.csv", header, np.column_stack([t, q, tau / gains]))
    log = read_log(path, robot=ur5, drive_gains=gains)
    np.testing.assert_allclose(log.tau, tau, rtol=1e-14)
    text = read_log(path, robot=ur5, drive_gains=",".join(map(str, gains)))  # as --drive-gains gives it
    np.testing.assert_array_equal(text.tau, log.tau)
    with pytest.raises(LogFileError, match="--drive-gains '1,x'"):
        read_log(path, robot=ur5, drive_gains="1,x")
    assert any("drive gain x current" in n for n in log.notes)
    with pytest.raises(LogFileError, match="motor current.*drive gains.*--drive-gains"):
        read_log(path, robot=ur5)
    with pytest.raises(LogFileError, match="5 drive gains for 6 joints"):
        read_log(path, robot=ur5, drive_gains=gains[:5])
    with pytest.raises(ParameterError, match="drive_gains.*> 0"):
        read_log(path, robot=ur5, drive_gains=-gains)
    bag = write_bag(tmp_path / "bag", "mcap", ur5.joint_names, t[:100], q[:100], v[:100], tau[:100] / gains)
    np.testing.assert_allclose(read_log(bag, robot=ur5, drive_gains=gains).tau, tau[:100], rtol=1e-14)


# ----------------------------------------------------------------------------- bad input
def _csv(robot, path, t, q, v, tau):
    header = ["t"] + [f"{w}_{n}" for w in ("q", "dq", "tau") for n in robot.joint_names]
    return write_csv(path, header, np.column_stack([t, q, v, tau]))


def test_few_nonfinite_rows_are_dropped_many_refused(ur5, tmp_path):
    """Up to 1 % of rows with NaN / inf are dropped and counted; more is refused, naming the column."""
    t, q, v, tau = motion(ur5)
    q2 = q.copy()
    q2[[100, 700], 2] = np.nan
    tau2 = tau.copy()
    tau2[900, 4] = np.inf
    log = read_log(_csv(ur5, tmp_path / "few.csv", t, q2, v, tau2), robot=ur5)
    assert len(log.t) == len(t) - 3 and np.isfinite(log.q).all()
    assert any("3 rows with NaN or inf dropped" in n and "line 102" in n for n in log.notes)
    q2[200:260, 1] = np.nan
    with pytest.raises(LogFileError, match=r"many.csv: 62 of 1500 rows.*column 'q_shoulder_lift_joint' has 60"):
        read_log(_csv(ur5, tmp_path / "many.csv", t, q2, v, tau), robot=ur5)


def test_time_that_goes_back_is_refused_repeated_stamps_dropped(ur5, tmp_path):
    """Time going back names the line; a repeated time stamp drops the later row."""
    t, q, v, tau = motion(ur5)
    t2 = t.copy()
    t2[500] = t2[498]
    with pytest.raises(LogFileError, match=r"back.csv: time goes back at line 502"):
        read_log(_csv(ur5, tmp_path / "back.csv", t2, q, v, tau), robot=ur5)
    t2[500] = t2[499]
    log = read_log(_csv(ur5, tmp_path / "same.csv", t2, q, v, tau), robot=ur5)
    assert len(log.t) == len(t) - 1 and any("1 rows whose time stamp repeats" in n for n in log.notes)


def test_gaps_reported_and_refused_above_the_threshold(ur5, tmp_path):
    """Steps above 5x the median are counted; one above 25x is refused with its time."""
    t, q, v, tau = motion(ur5)
    keep = np.ones(len(t), dtype=bool)
    keep[300:310] = False  # an 11-step hole: reported
    log = read_log(_csv(ur5, tmp_path / "hole.csv", t[keep], q[keep], v[keep], tau[keep]), robot=ur5)
    assert any("1 steps longer than 5x the median (the longest 22.000 ms)" in n for n in log.notes)
    keep[600:640] = False  # 41 steps: refused
    with pytest.raises(LogFileError, match=r"gap.csv: a gap of 82 ms at t = 1.198 s, 41x .*split the log there"):
        read_log(_csv(ur5, tmp_path / "gap.csv", t[keep], q[keep], v[keep], tau[keep]), robot=ur5)
    assert len(read_log(tmp_path / "gap.csv", robot=ur5, max_gap=50).t) == keep.sum()


def test_too_few_rows(ur5, tmp_path):
    """Two samples are refused."""
    t, q, v, tau = motion(ur5, n=2)
    with pytest.raises(LogFileError, match=r"short.csv: 2 rows, at least 3 are needed"):
        read_log(_csv(ur5, tmp_path / "short.csv", t, q, v, tau), robot=ur5)


def test_degrees_instead_of_radians(panda7, tmp_path):
    """q in degrees (outside the joint limits) and v in deg/s against q in rad are refused as degrees."""
    t, q, v, tau = motion(panda7)
    with pytest.raises(LogFileError, match=r"deg.csv: joint 'panda_joint1'.*outside its limits.*degrees\?"):
        read_log(_csv(panda7, tmp_path / "deg.csv", t, np.degrees(q), np.degrees(v), tau), robot=panda7)
    with pytest.raises(LogFileError, match=r"joint 'panda_joint1': the logged v is 57.3 x dq/dt.*deg/s"):
        read_log(_csv(panda7, tmp_path / "vdeg.csv", t, q, np.degrees(v), tau))  # no robot: the rate check
    with pytest.raises(LogFileError, match=r"q in degrees while v is in rad/s"):
        read_log(_csv(panda7, tmp_path / "qdeg.csv", t, np.degrees(q), v, tau))
    with pytest.raises(LogFileError, match=r"joint 'panda_joint3': the logged v is -1 x dq/dt"):
        read_log(_csv(panda7, tmp_path / "sign.csv", t, q, v * [1, 1, -1, 1, 1, 1, 1], tau))


def test_joint_names_or_order_that_do_not_fit_the_robot(panda7, ur5, tmp_path):
    """Missing joints list both sets; a wrong column count lists the robot's joints; columns in another
    order leave a joint's limits (Panda joint 4 is always negative)."""
    t, q, v, tau = motion(ur5)
    with pytest.raises(LogFileError, match=r"lack the robot 'panda'.*\['panda_joint1'.*its joints"):
        read_log(_csv(ur5, tmp_path / "ur5.csv", t, q, v, tau), robot=panda7)
    np.savez(tmp_path / "six.npz", t=t, q=q, tau=tau)
    with pytest.raises(LogFileError, match=r"6 position columns, the robot 'panda' has 7 joints \(panda_joint1, "):
        read_log(tmp_path / "six.npz", robot=panda7)
    t, q, v, tau = motion(panda7)
    swap = [0, 1, 3, 2, 4, 5, 6]
    np.savez(tmp_path / "swap.npz", t=t, q=q[:, swap], dq=v[:, swap], tau=tau[:, swap])
    with pytest.raises(LogFileError, match=r"joint 'panda_joint4': q spans .* another order"):
        read_log(tmp_path / "swap.npz", robot=panda7)


def test_no_torque_or_position_column(ur5, tmp_path):
    """A log without torque (or current), or without positions, is refused, saying how to name them."""
    t, q, v, tau = motion(ur5)
    header = ["t"] + [f"q_{n}" for n in ur5.joint_names] + [f"dq_{n}" for n in ur5.joint_names]
    with pytest.raises(LogFileError, match=r"notau.csv: no torque or current column \(roles found: q, v\)"):
        read_log(write_csv(tmp_path / "notau.csv", header, np.column_stack([t, q, v])), robot=ur5)
    np.savez(tmp_path / "noq.npz", t=t, tau=tau)
    with pytest.raises(LogFileError, match=r"noq.npz: no joint position column"):
        read_log(tmp_path / "noq.npz", robot=ur5)


def test_unreadable_files(ur5, tmp_path):
    """A missing file, a folder that is no bag, a broken npz, a cell that is no number: each named."""
    with pytest.raises(LogFileError, match="does not exist"):
        read_log(tmp_path / "nothing.csv")
    with pytest.raises(LogFileError, match="is a folder but not a ROS 2 bag"):
        read_log(tmp_path)
    (tmp_path / "broken.npz").write_bytes(b"PK\x03\x04 not really")
    with pytest.raises(LogFileError, match="broken.npz: not a readable .npz"):
        read_log(tmp_path / "broken.npz")
    (tmp_path / "text.csv").write_text("t,q_a,tau_a\n0,1,2\n0.1,abc,3\n0.2,1,1\n")
    with pytest.raises(LogFileError, match=r"text.csv, line 3: 'abc' is not a number"):
        read_log(tmp_path / "text.csv")
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "metadata.yaml").write_text("not: a bag\n")
    with pytest.raises(LogFileError, match="not a readable ROS 2 bag"):
        read_log(tmp_path / "bag")
    assert issubclass(LogFileError, ParameterError)


# ----------------------------------------------------------------------------- the real Panda log
def test_real_panda_log_notes_stale_rows_and_jitter(panda7):
    """Gaz et al.'s Panda log: 20544 rows, 1255 stale ones and steps of 0.7 to 8.81 ms are reported."""
    log = read_log(panda_log(), robot=panda7)
    assert log.q.shape == (20544, 7) and log.v is not None and log.joint_names == tuple(panda7.joint_names)
    notes = "\n".join(log.notes)
    assert "1255 rows (6.1 %) repeat the previous row's q exactly" in notes
    assert "time steps: median 1.000 ms (1000 Hz), smallest 0.700 ms, largest 8.810 ms" in notes
    assert log.rate == 1000.0
    # its logged dq is the rate of its q: integrated over 50 ms windows, within 0.1 % on every joint
    ratio = next(n for n in log.notes if n.startswith("logged v / (dq/dt of q)")).split()
    low, high = float(ratio[6]), float(ratio[8])
    assert 0.999 <= low <= high <= 1.001 and ratio[10] == "7"
