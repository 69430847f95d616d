"""The node's logic and the robot side without a master: messages go through their wire format,
the :class:`Inbox` and :class:`PlannerCore` take the steps, and an episode gives the benchmark's row."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import pytest
from ros_harness import NO_ROSPY, wire

pytest.importorskip("rospy", reason=NO_ROSPY)
pytest.importorskip("nav_msgs.msg", reason=NO_ROSPY)

from nav_msgs.msg import OccupancyGrid

from alcon.eval.runner import RunConfig, run_episode
from alcon.planners.waypoint import Candidate
from alcon.ros.core import Inbox, PlannerCore, StartJob, StepJob, SyncConfig, Task, TaskOptions
from alcon.ros.messages import read_candidates, read_look_at, read_map, read_markers, read_pose
from alcon.ros.robot import EpisodeRobot, Report, play
from alcon.ros.ros1_messages import (
    candidates_message,
    detection_markers,
    goal_message,
    look_at_message,
    map_message,
    pose_message,
)
from alcon.world.map_io import RosMap


class Loopback:
    """The node's inbox and core, reached through serialised messages instead of topics."""

    def __init__(self) -> None:
        self.inbox = Inbox(SyncConfig(replan_period_s=0.0))
        self.core = PlannerCore()
        self.steps = 0
        self.looks: list[tuple[float, float] | None] = []

    def send_task(self, prior: RosMap, candidates: Sequence[Candidate], options: TaskOptions, stamp: int) -> None:
        self.inbox.put_prior(stamp, read_map(wire(map_message(prior, stamp, "map"))))
        labels, ks = [c.label for c in candidates], [c.k_m for c in candidates]
        cands = read_candidates(wire(candidates_message(candidates, stamp, "map")), labels, ks)
        self.inbox.put_task(Task(stamp, tuple(cands), options))

    def send_report(self, report: Report, view_stamps: Sequence[int], stamp: int) -> None:
        for pose, s in [*zip(report.views, view_stamps, strict=True), (report.pose, stamp)]:
            self.inbox.put_pose(*read_pose(wire(pose_message(pose, s, "map"))))
        updates, problems = read_markers(wire(detection_markers(report.detections, stamp, "map")))
        assert not problems
        self.inbox.put_markers(updates)
        msg = wire(map_message(report.internal, stamp, "map"), OccupancyGrid)
        self.inbox.put_map(stamp, "map", read_map(msg))

    def receive(self, stamp: int) -> tuple[tuple[float, float], tuple[float, float] | None]:
        for _ in range(3):
            job = self.inbox.take()
            assert job is not None, "every input is there: a job is due at once"
            out = self.core.run(job)
            self.inbox.done(job, out)
            if isinstance(job, StepJob):
                self.steps += 1
                assert out is not None and out.goal is not None and job.stamp == stamp
                g = out.goal
                _, (x, y, _yaw) = read_pose(wire(goal_message(g.xy, g.yaw_rad, g.stamp, "map")))
                _, look = read_look_at(wire(look_at_message(g.look_at_xy, g.stamp, "map")))
                assert look == g.look_at_xy  # None (NaN on the wire) or the point, exactly
                self.looks.append(look)
                return (x, y), look
            assert isinstance(job, StartJob)
        raise AssertionError("no step")


CONFIG = RunConfig(("procedural:3",), seed=0)


@pytest.mark.parametrize("planner", ["nf", "alcon+"])
def test_an_episode_through_the_messages_is_the_benchmarks(planner: str) -> None:
    if planner != "nf":
        pytest.importorskip("torch")
        pytest.importorskip("sentence_transformers")
    for episode in (0, 1):
        robot = EpisodeRobot(CONFIG, episode)
        link = Loopback()
        times = play(robot, link, planner)
        row = robot.row(planner, times)
        direct = run_episode(CONFIG, robot.spec, planner)
        assert dataclasses.replace(row, decision_ms_median=0.0) == dataclasses.replace(direct, decision_ms_median=0.0)
        assert link.steps == row.decisions
        assert None in link.looks  # frontiers face the unknown side: no look-at point on the wire
