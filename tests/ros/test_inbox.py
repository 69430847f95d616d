"""When the node steps and on what: the :class:`Inbox`'s snapshots, on a clock the test turns (no ROS at all)."""

from __future__ import annotations

import numpy as np
import pytest

from alcon.errors import AlconError
from alcon.planners.waypoint import Candidate, ObjectDetection
from alcon.ros.core import Goal, Inbox, Output, PlannerCore, StartJob, StepJob, SyncConfig, Task, TaskOptions, task_options
from alcon.ros.messages import MarkerUpdate
from alcon.world.map_io import RosMap

S = 1_000_000_000  # 1 s in ns
MAP = RosMap(np.zeros((10, 10), np.int8), 0.1, (0.0, 0.0, 0.0))
TASK = (Candidate(0.5, 0.5, "bed", 1.0),)


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def inbox(**sync: float) -> tuple[Inbox, Clock, list[tuple[str, str]]]:
    clock, said = Clock(), []
    box = Inbox(SyncConfig(**sync), log=lambda level, line: said.append((level, line)), clock=clock)
    return box, clock, said


def detections(stamp: int, *labels: str) -> list[MarkerUpdate]:
    out = [MarkerUpdate("clear", ("", 0), stamp)]
    out += [MarkerUpdate("set", ("objects", i), stamp, ObjectDetection(label, (0.5, 0.5), (0.1, 0.1), id=i))
            for i, label in enumerate(labels)]
    return out


def started(box: Inbox, stamp: int = 10 * S) -> None:
    box.put_prior(stamp, MAP)
    box.put_task(Task(stamp, TASK))
    assert isinstance(box.take(), StartJob)


def test_a_step_waits_for_the_poses_and_detections_stamped_up_to_its_map() -> None:
    box, clock, said = inbox(sync_timeout_s=1.0)
    started(box)
    box.put_pose(11 * S, (0.1, 0.1, 0.0))
    box.put_map(13 * S, "map", MAP)
    box.put_pose(12 * S, (0.2, 0.1, 0.0))
    assert box.take() is None  # no pose stamped 13 s yet, nor detections
    box.put_markers(detections(13 * S, "sofa"))
    assert box.take() is None
    box.put_pose(13 * S, (0.3, 0.1, 1.0))
    box.put_pose(14 * S, (0.9, 0.9, 0.0))  # after the map: the next step's
    job = box.take()
    assert isinstance(job, StepJob) and job.trigger == "map" and job.stamp == 13 * S
    assert job.views == ((0.1, 0.1, 0.0), (0.2, 0.1, 0.0)) and job.pose == (0.3, 0.1, 1.0)
    assert [d.label for d in job.detections] == ["sofa"]
    assert box.take() is None and not said
    box.put_map(15 * S, "map", MAP)
    clock.now += 1.5  # nothing more comes: the step goes ahead, and says so once
    job = box.take()
    assert isinstance(job, StepJob) and job.views == () and job.pose == (0.9, 0.9, 0.0)
    assert len(said) == 1 and "went ahead without the poses and detections" in said[0][1]


def test_a_task_waits_for_its_prior_map_and_forgets_what_came_before_it() -> None:
    box, clock, said = inbox(sync_timeout_s=1.0)
    box.put_task(Task(10 * S, TASK))
    assert box.take() is None and said[0][0] == "warn" and "before any prior map" in said[0][1]
    old = RosMap(np.zeros((4, 4), np.int8), 0.1, (0.0, 0.0, 0.0))
    box.put_prior(9 * S, old)
    box.put_pose(9 * S, (0.1, 0.1, 0.0))
    box.put_map(9 * S, "map", MAP)
    assert box.take() is None  # waiting, up to 1 s, for a prior map stamped 10 s or later
    box.put_prior(10 * S, MAP)
    job = box.take()
    assert isinstance(job, StartJob) and job.prior is MAP
    assert box.take() is None  # the map stamped 9 s is the last task's
    box.put_task(Task(20 * S, TASK))
    clock.now += 1.5
    job = box.take()
    assert isinstance(job, StartJob) and job.prior is MAP  # no newer prior map came: the last one
    box.put_task(Task(20 * S, TASK))  # a latched repeat
    assert box.take() is None


def test_reaching_the_goal_waits_for_a_map_then_goes_ahead() -> None:
    box, clock, _ = inbox(sync_timeout_s=1.0, replan_period_s=0.0)
    started(box)
    box.put_markers(detections(11 * S))
    box.put_pose(11 * S, (0.1, 0.1, 0.0))
    box.put_map(11 * S, "map", MAP)
    job = box.take()
    assert isinstance(job, StepJob)
    box.done(job, Output(Goal(11 * S, "map", (0.75, 0.75), 0.0, None), "frontier"))
    box.put_pose(12 * S, (0.5, 0.5, 0.0))
    box.put_pose(13 * S, (0.7, 0.8, 0.0))  # within 0.2 m of the goal
    assert box.take() is None
    clock.now += 1.5
    job = box.take()
    assert isinstance(job, StepJob) and job.trigger == "reached" and job.pose == (0.7, 0.8, 0.0) and job.views == ((0.5, 0.5, 0.0),)
    box.done(job, Output(Goal(11 * S, "map", (0.7, 0.8), 0.0, None), "done"))
    box.put_pose(14 * S, (0.7, 0.8, 0.0))
    clock.now += 10
    assert box.take() is None  # "done" is no goal to reach, and there is no timer


def test_the_timer_replans_on_the_last_map() -> None:
    box, clock, _ = inbox(replan_period_s=5.0)
    started(box)
    box.put_markers(detections(11 * S))
    box.put_pose(11 * S, (0.1, 0.1, 0.0))
    box.put_map(11 * S, "map", MAP)
    box.done(box.take(), None)  # type: ignore[arg-type]
    clock.now += 4.9
    assert box.take() is None
    clock.now += 0.2
    job = box.take()
    assert isinstance(job, StepJob) and job.trigger == "timer" and job.pose == (0.1, 0.1, 0.0)


def test_a_step_on_a_map_returns_a_free_goal_on_it() -> None:
    data = np.full((30, 30), -1, np.int8)
    data[5:25, 5:15] = 0
    m = RosMap(data, 0.1, (0.0, 0.0, 0.0))
    core = PlannerCore()
    core.run(StartJob(Task(1, TASK, TaskOptions("nf")), m))
    out = core.run(StepJob(2, "map", m, (), (1.0, 1.0, 0.0), (), "map"))
    assert out is not None and out.goal is not None and out.status == "frontier"
    x, y = out.goal.xy
    assert data[int(y / 0.1), int(x / 0.1)] == 0 and out.goal.look_at_xy is None  # a frontier: no point to face
    refused: list[str] = []
    core.log = lambda level, line: refused.append(line)
    assert core.run(StepJob(3, "map", m, (), (3.5, 2.9, 0.0), (), "map")) is None  # the pose is off the map
    assert len(refused) == 1 and "no step" in refused[0]


def test_a_goal_that_faces_a_detection_carries_its_look_at_point() -> None:
    data = np.full((30, 30), -1, np.int8)
    data[5:25, 5:15] = 0
    m = RosMap(data, 0.1, (0.0, 0.0, 0.0))
    core = PlannerCore()
    core.run(StartJob(Task(1, TASK, TaskOptions("nf")), m))
    bed = ObjectDetection("bed", (1.0, 2.4), (0.2, 0.2), id=1)  # box x 0.9..1.1, y 2.3..2.5
    out = core.run(StepJob(2, "map", m, (), (1.0, 0.6, 0.0), (bed,), "map"))
    # The reachable cell nearest the robot (row 6, col 10) within 1.2 m of the box: row 11 (y 1.15,
    # 1.15 m below it), col 10; it faces the box's nearest point, (1.05, 2.3), due +y.
    assert out is not None and out.goal is not None and out.status == "approach target"
    assert out.goal.xy == pytest.approx((1.05, 1.15)) and out.goal.look_at_xy == pytest.approx((1.05, 2.3))
    assert out.goal.yaw_rad == pytest.approx(np.pi / 2)


def test_task_options_from_parameters() -> None:
    assert task_options("nf", [0, 3, 2], 5, 6) == TaskOptions("nf", (0, 3, 2), 5, 6.0)
    assert task_options("alcon+", None, 0, 6.0).seed is None
    for bad in ((" ", None, 0, 6.0), ("nf", "x", 0, 6.0), ("nf", [1, -1], 0, 6.0), ("nf", None, -1, 6.0), ("nf", None, 0, "inf")):
        with pytest.raises(AlconError):
            task_options(*bad)
