"""When the node steps and on what: the :class:`Inbox`'s snapshots, on a clock the test turns (no ROS at all)."""

from __future__ import annotations

import numpy as np
import pytest

from alcon.errors import AlconError
from alcon.planners.waypoint import Candidate, ObjectDetection
from alcon.ros.core import (
    VIEWS,
    DisplayTopics,
    Goal,
    Inbox,
    Output,
    PlannerCore,
    ProgressWatch,
    StartJob,
    StepJob,
    SyncConfig,
    Task,
    TaskOptions,
    task_options,
)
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


@pytest.mark.parametrize("k_error", ["uniform", "gaussian"])
def test_the_task_tells_the_planner_what_k_means(k_error: str) -> None:
    data = np.full((30, 30), -1, np.int8)
    data[5:25, 5:15] = 0
    m = RosMap(data, 0.1, (0.0, 0.0, 0.0))
    core = PlannerCore()
    core.run(StartJob(Task(1, TASK, TaskOptions("nf", k_error=k_error)), m))  # type: ignore[arg-type]
    core.run(StepJob(2, "map", m, (), (1.0, 1.0, 0.0), (), "map"))
    assert core.planner is not None and core.planner.decision is not None
    assert core.planner.decision.obs.prior.k_error == k_error


@pytest.mark.parametrize("anchored", [False, True])
def test_the_task_tells_the_planner_whether_the_prior_is_anchored(anchored: bool) -> None:
    data = np.full((30, 30), -1, np.int8)
    data[5:25, 5:15] = 0
    m = RosMap(data, 0.1, (0.0, 0.0, 0.0))
    core = PlannerCore()
    core.run(StartJob(Task(1, TASK, TaskOptions("nf", anchored=anchored)), m))
    core.run(StepJob(2, "map", m, (), (1.0, 1.0, 0.0), (), "map"))
    assert core.planner is not None and core.planner.decision is not None
    assert core.planner.decision.obs.prior.anchored is anchored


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
    assert task_options("alcon+reg", None, 0, 6.0).k_error == "uniform"
    assert task_options("alcon+reg", None, 0, 6.0, "gaussian").k_error == "gaussian"
    with pytest.raises(AlconError, match="candidate_k_error must be one of uniform, gaussian, got 'normal'"):
        task_options("nf", None, 0, 6.0, "normal")
    assert task_options("alcon+reg", None, 0, 6.0).anchored is False
    assert task_options("alcon+reg", None, 0, 6.0, "gaussian", True).anchored is True
    with pytest.raises(AlconError, match="candidate_anchored must be true or false, got 'yes'"):
        task_options("nf", None, 0, 6.0, "uniform", "yes")
    with pytest.raises(AlconError, match="candidate_anchored must be true or false, got 1"):
        task_options("nf", None, 0, 6.0, "uniform", 1)
    for bad in ((" ", None, 0, 6.0), ("nf", "x", 0, 6.0), ("nf", [1, -1], 0, 6.0), ("nf", None, -1, 6.0), ("nf", None, 0, "inf")):
        with pytest.raises(AlconError):
            task_options(*bad)


# ----------------------------------------------------------------------------------------- the goal's end


def driving(box: Inbox, seq: int, stamp: int = 11 * S) -> StepJob:
    """A map step whose goal ``seq`` at (0.75, 0.75) is being driven to."""
    box.put_markers(detections(stamp))
    box.put_pose(stamp, (0.1, 0.1, 0.0))
    box.put_map(stamp, "map", MAP)
    job = box.take()
    assert isinstance(job, StepJob) and job.trigger == "map"
    box.done(job, Output(Goal(stamp, "map", (0.75, 0.75), 0.0, None, seq), "frontier"))
    return job


def test_a_failed_goal_replans_at_once_on_the_last_map_and_says_which_failed() -> None:
    box, clock, _ = inbox(replan_period_s=0.0)
    started(box)
    driving(box, seq=1)
    assert box.take() is None
    assert not box.goal_ended(7, failed=True)  # not the goal being driven to: old news
    assert box.take() is None
    assert box.goal_ended(1, failed=True)
    job = box.take()
    assert isinstance(job, StepJob) and job.trigger == "result" and job.failed_goal == 1 and job.stamp == 11 * S
    assert job.pose == (0.1, 0.1, 0.0) and job.views == ()
    box.done(job, Output(Goal(11 * S, "map", (0.2, 0.9), 0.0, None, 2), "frontier"))
    assert box.goal_ended(2, failed=False)  # preempted: a replan, nothing given up on ...
    assert box.take() is None  # ... but not at once again before a new map: a base that refuses all is not asked in a loop
    clock.now += 100
    assert box.take() is None
    box.put_markers(detections(12 * S))
    box.put_pose(12 * S, (0.2, 0.2, 0.0))
    box.put_map(12 * S, "map", MAP)
    job = box.take()
    assert isinstance(job, StepJob) and job.trigger == "map" and job.failed_goal is None
    box.done(job, Output(Goal(12 * S, "map", (0.5, 0.9), 0.0, None, 3), "frontier"))
    assert box.goal_ended(3, failed=True)
    job = box.take()
    assert isinstance(job, StepJob) and job.trigger == "result" and job.failed_goal == 3  # a new map: at once again


def test_news_of_a_goal_during_the_next_step_is_dropped_by_its_goal() -> None:
    box, _, _ = inbox(replan_period_s=0.0)
    started(box)
    driving(box, seq=1)
    box.put_markers(detections(12 * S))
    box.put_pose(12 * S, (0.2, 0.2, 0.0))
    box.put_map(12 * S, "map", MAP)
    job = box.take()
    assert isinstance(job, StepJob) and job.trigger == "map"
    assert box.goal_ended(1, failed=True)  # goal 1 aborted while the step on the new map ran
    box.done(job, Output(Goal(12 * S, "map", (0.5, 0.9), 0.0, None, 2), "frontier"))
    assert box.take() is None  # goal 2 replaced it


def test_the_core_gives_up_on_its_last_goal_only() -> None:
    # 60 x 30 cells of 0.1 m: walls around, free columns 15..44, unknown beside them: the two frontier
    # clusters are columns 15 and 44; the robot at (2.0, 1.5) m is nearer the west one.
    data = np.full((30, 60), -1, np.int8)
    data[:, 15:45] = 0
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    m = RosMap(data, 0.1, (0.0, 0.0, 0.0))
    core = PlannerCore()
    core.run(StartJob(Task(1, TASK, TaskOptions("nf")), m))
    pose = (2.0, 1.5, 0.0)
    west = core.run(StepJob(2, "map", m, (), pose, (), "map"))
    assert west is not None and west.goal is not None and west.goal.seq == 1 and west.goal.xy == pytest.approx((1.55, 1.45))
    again = core.run(StepJob(2, "map", m, (), pose, (), "result", failed_goal=7))  # not its goal: nothing given up on
    assert again is not None and again.goal is not None and again.goal.seq == 2 and again.goal.xy == pytest.approx((1.55, 1.45))
    east = core.run(StepJob(2, "map", m, (), pose, (), "result", failed_goal=2))
    assert east is not None and east.goal is not None and east.goal.seq == 3 and east.goal.xy == pytest.approx((4.45, 1.45))


def test_the_view_holds_what_is_asked_for() -> None:
    data = np.full((30, 60), -1, np.int8)
    data[:, 15:45] = 0
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    m = RosMap(data, 0.1, (0.0, 0.0, 0.0))
    core = PlannerCore()
    assert core.view(VIEWS).frontiers is None  # no task yet
    core.run(StartJob(Task(1, (Candidate(3.0, 1.5, "bed", 0.5),), TaskOptions("nf")), m))
    view = core.view(["candidates_viz"])
    assert view.frontiers is None and view.candidates_viz is not None
    assert [f.ns for f in view.candidates_viz] == ["pvp", "pvp_k", "pvp_label"] and view.candidates_viz[0].center_xy == (3.0, 1.5)
    core.run(StepJob(2, "map", m, (), (2.0, 1.5, 0.0), (), "map"))
    view = core.view(VIEWS)
    assert view.frontiers is not None and [f.ns for f in view.frontiers] == ["frontiers", "frontier_goals"] * 2
    west = np.array(view.frontiers[0].points_xy)
    assert west == pytest.approx(np.array([(1.55, 0.15 + 0.1 * r) for r in range(28)]))  # column 15, rows 1..28
    assert view.frontiers[1].center_xy == pytest.approx((1.55, 1.45))
    assert view.score_map is None and view.belief is None  # nf has neither
    assert view.path is not None and view.path[0] == pytest.approx((2.05, 1.55)) and view.path[-1] == pytest.approx((1.55, 1.45))
    assert VIEWS == tuple(DisplayTopics.__dataclass_fields__) == ("frontiers", "candidates_viz", "score_map", "belief", "path")


def test_no_progress_for_the_timeout_stalls_the_goal_once() -> None:
    clock = Clock()
    watch = ProgressWatch(10.0, 0.2, clock)
    watch.start(1, (5.0, 0.0))
    clock.now += 6
    watch.feed(1, (1.0, 0.0))  # 4 m away: progress
    clock.now += 6
    watch.feed(1, (1.005, 0.0))  # 5 mm nearer is no progress
    watch.feed(2, (4.0, 0.0))  # another goal's feedback
    assert watch.stalled() is None
    clock.now += 4.5
    assert watch.stalled() == 1 and watch.stalled() is None  # 10.5 s since the last progress; said once
    watch.start(3, (5.0, 0.0))
    clock.now += 9
    watch.start(4, (5.0, 0.0))  # the same goal sent again is no progress
    clock.now += 1.5
    assert watch.stalled() == 4
    watch.start(5, (0.0, 0.0))
    for _ in range(5):
        clock.now += 4
        watch.feed(5, (0.1, 0.0))  # within the tolerance: arrived, finishing
    assert watch.stalled() is None
    watch.stop()
    clock.now += 100
    assert watch.stalled() is None
    off = ProgressWatch(0.0, 0.2, clock)
    off.start(1, (5.0, 0.0))
    clock.now += 1e6
    assert off.stalled() is None


def test_only_the_steps_own_warnings_are_the_planners() -> None:
    import threading
    import warnings

    from alcon.ros.core import own_warnings

    def elsewhere() -> None:  # as rospy's threads do while a step runs
        warnings.warn("notifyAll() is deprecated, use notify_all() instead", DeprecationWarning, stacklevel=2)
        warnings.warn("a warning of another thread", UserWarning, stacklevel=2)

    with pytest.warns(UserWarning, match="another thread") as shown:  # shown as ever, not the planner's
        with own_warnings() as caught:
            warnings.warn("the internal map outgrew the planning frame", UserWarning, stacklevel=2)
            t = threading.Thread(target=elsewhere)
            t.start()
            t.join()
            warnings.warn("the internal map outgrew the planning frame", UserWarning, stacklevel=2)  # each time
            warnings.warn("unclosed <socket.socket fd=8>", ResourceWarning, stacklevel=2)  # a collected socket of rospy's
    assert caught == ["the internal map outgrew the planning frame"] * 2
    assert [str(w.message) for w in shown] == ["a warning of another thread"]  # the deprecation stays hidden
