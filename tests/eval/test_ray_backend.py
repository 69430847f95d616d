"""``--backend ray``: the same rows as serial, errors as one line, no Ray left running."""

from __future__ import annotations

import importlib.util
from dataclasses import replace

import pytest

ray = pytest.importorskip("ray")

from alcon.errors import AlconError  # noqa: E402
from alcon.eval.benchmark import BenchmarkConfig, run_benchmark  # noqa: E402
from alcon.eval.ray_backend import run_ray  # noqa: E402
from alcon.eval.runner import RunConfig  # noqa: E402
from alcon.eval.store import EpisodeStore  # noqa: E402

HOMES = ("procedural:0", "procedural:1")
PLANNERS = ("rf", "nf", "oracle")


def _rows(out):
    store = EpisodeStore(out / "episodes.sqlite")
    try:
        rows = store.rows()
    finally:
        store.close()
    return sorted((replace(r, decision_ms_median=0.0) for r in rows), key=lambda r: (r.episode, r.planner))


@pytest.mark.slow
def test_ray_rows_equal_serial_rows(tmp_path, capsys):
    run = RunConfig(HOMES, 0)
    outs = {}
    for backend in ("serial", "ray"):
        outs[backend] = tmp_path / backend
        run_benchmark(BenchmarkConfig(run, PLANNERS, 6, outs[backend], backend=backend, workers=2, progress=backend == "ray"))
    assert "; Ray start-up " in capsys.readouterr().err  # the log line has it apart from the run
    serial, parallel = _rows(outs["serial"]), _rows(outs["ray"])
    assert len(serial) == 6 * len(PLANNERS)
    assert parallel == serial  # every column but the wall-clock decision_ms_median
    assert not ray.is_initialized()  # the backend shut down the Ray it started
    assert (outs["ray"] / "summary.json").is_file()
    if importlib.util.find_spec("matplotlib") is not None:  # figures need the viz extra
        assert "spl_vs_k.png" in (outs["ray"] / "report.md").read_text() and (outs["ray"] / "spl_vs_k.png").is_file()


def test_no_jobs_start_no_ray():
    assert list(run_ray(RunConfig(HOMES, 0), [], 2, None)) == []
    assert not ray.is_initialized()


def test_bad_worker_count_is_refused():
    with pytest.raises(AlconError, match="workers"):
        list(run_ray(RunConfig(HOMES, 0), [(0, ("rf",))], 0, None))


@pytest.mark.slow
def test_a_worker_error_arrives_as_one_alcon_error_and_ray_is_shut_down(tmp_path):
    run = RunConfig((str(tmp_path / "missing.yaml"),), 0)
    with pytest.raises(AlconError) as info:
        list(run_ray(run, [(0, ("rf",)), (1, ("rf",))], 1, None))
    assert type(info.value) is AlconError
    assert "missing.yaml" in str(info.value) and len(str(info.value).splitlines()) == 1
    assert not ray.is_initialized()


@pytest.mark.slow
def test_an_initialised_ray_is_used_and_left_running():
    ray.init(num_cpus=1, include_dashboard=False)
    try:
        startup: list[float] = []
        results = list(run_ray(RunConfig(HOMES, 0), [(0, ("rf",)), (1, ("rf",))], 1, None, started=startup.append))
        assert sorted(e for e, _ in results) == [0, 1]
        assert all(len(rows) == 1 and rows[0].planner == "rf" for _, rows in results)
        assert ray.is_initialized()
        assert len(startup) == 1 and 0.0 <= startup[0] < 1.0  # nothing to start: it was running
    finally:
        ray.shutdown()
