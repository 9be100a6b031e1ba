import pytest
from edgefollow.evaluation.config import EvaluateConfig, PreviewStudy, SearchGrid
from edgefollow.evaluation.executors import LocalExecutor
from edgefollow.evaluation.leaderboard import LEADERBOARD, PREVIEW_STUDY, SWEEP, with_limits
from edgefollow.evaluation.metrics import EpisodeMetrics
from edgefollow.evaluation.provenance import PROVENANCE_COLUMNS
from edgefollow.evaluation.runner import JobResult
from edgefollow.evaluation.speed import SpeedGrid, next_index, search_result, search_speeds
from edgefollow.evaluation.sweep import run_evaluation
from edgefollow.evaluation.tables import effective_preview, leaderboard_rows, preview_rows, sweep_rows

GRID = SpeedGrid.from_config(SearchGrid())
#: The synthetic controller's limit (m/s): it completes the contour at v <= 47 mm/s.
LIMIT_M_S = 0.047


def threshold(limit):
    return lambda wave: [speed <= limit + 1e-12 for _, speed in wave]


@pytest.mark.parametrize(
    ("limit", "top", "coarse", "first_failure", "low_failure", "search"),
    [
        (0.047, 0.047, 0.040, 0.050, None, 0.047),
        (0.050, 0.050, 0.050, 0.060, None, 0.050),
        (0.0005, 0.0, 0.0, 0.010, 0.002, 0.0),
        (0.003, 0.0, 0.0, 0.010, 0.005, 0.003),  # passes 2 mm/s, fails 5 mm/s: not a tolerable 3 mm/s
        (0.0095, 0.009, 0.0, 0.010, None, 0.009),
        (0.499, 0.499, 0.490, 0.500, None, 0.499),
        (1.0, 0.500, 0.500, None, None, 0.500),
    ],
)
def test_search_finds_the_known_limit(limit, top, coarse, first_failure, low_failure, search):
    result = search_speeds(["c"], GRID, threshold(limit))["c"]
    assert result.top_speed == pytest.approx(top)
    assert result.coarse_top_speed == pytest.approx(coarse)
    assert result.first_failure == (None if first_failure is None else pytest.approx(first_failure))
    assert result.low_speed_failure == (None if low_failure is None else pytest.approx(low_failure))
    assert result.search_speed == pytest.approx(search)
    assert result.at_cap == (first_failure is None)
    assert result.monotone


def test_search_runs_low_speeds_then_coarse_then_bisects_with_the_probes_above():
    waves = []

    def evaluate(wave):
        waves.append([round(speed * 1000) for _, speed in wave])
        return threshold(LIMIT_M_S)(wave)

    search_speeds(["c"], GRID, evaluate)
    # the low speeds in one round, the probes above the failure with the first bisection step
    assert waves == [[2, 5], [10], [20], [30], [40], [50], [45, 60, 70, 80], [47], [48]]


@pytest.mark.parametrize("passes", [{2, 5, 10, 20, 30, 50, 60}, set(range(1, 48)), {2, 5, *range(10, 130)}, set()])
def test_rounds_of_pending_speeds_give_the_one_speed_at_a_time_result(passes):
    def one_at_a_time():
        known: dict[int, bool] = {}
        while (k := next_index(GRID, known)) is not None:
            known[k] = k in passes
        return search_result(GRID, known)

    assert search_speeds(["c"], GRID, lambda w: [round(v * 1000) in passes for _, v in w])["c"] == one_at_a_time()


def test_the_low_speed_rule_fails_a_controller_that_fails_at_2_mm_s():
    """A loop that only works fast (fails at 2 mm/s, passes 10-60 mm/s) has tolerable speed 0, reported."""
    result = search_speeds(["c"], GRID, lambda w: [0.009 < v <= 0.060 for _, v in w])["c"]
    assert result.top_speed == 0.0 and result.low_speed_failure == pytest.approx(0.002)
    assert result.search_speed == pytest.approx(0.060)  # what the scan above the low speeds found
    assert not result.monotone  # passes above a failure
    assert not result.at_cap


def test_a_pass_above_the_first_failure_is_found_and_reported():
    passes = {2, 5, 10, 20, 30, 50, 60}  # fails at 40, passes at 50 and 60 again
    result = search_speeds(["c"], GRID, lambda w: [round(v * 1000) in passes for _, v in w])["c"]
    assert result.top_speed == pytest.approx(0.030) and result.first_failure == pytest.approx(0.040)
    assert not result.monotone and result.highest_pass == pytest.approx(0.060)
    no_probe = SpeedGrid.from_config(SearchGrid(probe_above=0))
    hidden = search_speeds(["c"], no_probe, lambda w: [round(v * 1000) in passes for _, v in w])["c"]
    assert hidden.monotone  # without the probe the pass at 50 mm/s would not be seen


def test_the_cap_is_where_the_episode_length_is_the_limit():
    from edgefollow.envs.config import MAX_TANGENTIAL_SPEED_M_S, EnvConfig
    from edgefollow.envs.edge_env import END_MARGIN_M, START_OFFSET_M

    assert SearchGrid().maximum_m_s == MAX_TANGENTIAL_SPEED_M_S == 0.5
    followable = 0.15 - START_OFFSET_M - END_MARGIN_M  # Straight and Step
    assert followable / MAX_TANGENTIAL_SPEED_M_S / EnvConfig().period == pytest.approx(10.0)


def test_searches_run_in_waves_and_reuse_known_results():
    waves = []

    def evaluate(wave):
        waves.append(len(wave))
        return [speed <= (0.047 if key == "a" else 0.023) + 1e-12 for key, speed in wave]

    known = {"a": {GRID.index(v): v <= 0.047 for v in (0.002, 0.005, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06)}}
    results = search_speeds(["a", "b"], GRID, evaluate, known)
    assert results["a"].top_speed == pytest.approx(0.047)
    assert results["b"].top_speed == pytest.approx(0.023)
    assert waves[0] == 2 + 3  # both searches advance together (b's low speeds; a's 45 and probes 70, 80)
    assert sum(waves) == 5 + 12  # a: 45, 47, 48, probes 70, 80; b: 2, 5, 10, 20, 30, 25, 22, 23, 24, 40, 50, 60


def test_non_monotone_results_are_flagged():
    passes = {2, 5, 10, 20, 30, 50}  # fails at 40 but passes again at 50
    result = search_speeds(["c"], GRID, lambda w: [round(v * 1000) in passes for _, v in w])["c"]
    assert result.top_speed == pytest.approx(0.030) and result.first_failure == pytest.approx(0.040)
    assert not result.monotone and result.highest_pass == pytest.approx(0.050)


def test_a_preview_study_grid_without_low_speeds():
    import dataclasses

    no_low = dataclasses.replace(GRID, low=())
    calls = []

    def evaluate(wave):
        calls.extend((key, round(speed * 1000)) for key, speed in wave)
        return threshold(LIMIT_M_S)(wave)

    search_speeds(["main", "study"], GRID, evaluate, grid_of={"study": no_low})
    assert ("main", 2) in calls and ("study", 2) not in calls and ("study", 10) in calls


def test_grid_checks_and_conversions():
    assert GRID.coarse()[:3] == [10, 20, 30] and GRID.coarse()[-1] == 500 and GRID.low == (2, 5)
    assert GRID.speed(47) == 0.047 and GRID.index(0.047) == 47 and GRID.index(0.0475) is None
    odd = SpeedGrid.from_config(SearchGrid(start_m_s=0.01, coarse_step_m_s=0.02, maximum_m_s=0.1))
    assert odd.coarse() == [10, 30, 50, 70, 90, 100]
    with pytest.raises(ValueError, match="multiple of resolution"):
        SpeedGrid.from_config(SearchGrid(start_m_s=0.0105))
    with pytest.raises(ValueError, match="not finished"):
        search_result(GRID, {})
    assert next_index(GRID, {}) == 2 and next_index(GRID, {2: True, 5: True}) == 10
    with pytest.raises(ValueError, match="low_speeds_m_s"):
        EvaluateConfig(search=SearchGrid(low_speeds_m_s=(0.0025,))).validate()
    with pytest.raises(ValueError, match="low_speeds_m_s"):
        EvaluateConfig(search=SearchGrid(low_speeds_m_s=(0.02,))).validate()
    with pytest.raises(ValueError, match="probe_above"):
        EvaluateConfig(search=SearchGrid(probe_above=-1)).validate()


def fake_run_job(job):
    """A synthetic controller: completes at v <= 47 mm/s, except seed 3 which fails above 45 mm/s."""
    episodes = []
    for seed in job.seeds:
        limit = 0.045 if seed == 3 else LIMIT_M_S
        ok = job.tangential_speed <= limit + 1e-12
        rms = 10.0 * job.tangential_speed + 0.1 * seed
        trace = (0.1, -0.2) if job.keep_trace else ()
        reason = "success" if ok else "excessive_force"
        episodes.append(EpisodeMetrics(rms, 2 * rms, ok, 1.0 if ok else 0.5, reason, 0.001, 20, trace))
    return JobResult(job, tuple(episodes), "")


def test_pipeline_on_the_synthetic_controller():
    config = EvaluateConfig(
        controllers=("synthetic",),
        path_controllers=(),
        tasks=("straight",),
        seeds=(0, 1, 2),
        preview_study=PreviewStudy(enabled=False),
    )
    with LocalExecutor(workers=1, progress=False, function=fake_run_job) as executor:
        results = run_evaluation(config, executor)
    (row,) = leaderboard_rows(results, {})
    assert (row["top_speed_mm_s"], row["coarse_top_speed_mm_s"], row["first_failure_mm_s"]) == ("47", "40", "50")
    assert row["rms_force_error_n"] == "0.3000" and row["n_seeds"] == "3" and row["seeds"] == "0;1;2"
    sweep = sweep_rows(results, {})
    assert [r["tangential_speed_mm_s"] for r in sweep] == [str(v) for v in range(10, 101, 10)]
    assert [r["success_rate"] for r in sweep[3:6]] == ["1.0000", "0.0000", "0.0000"]
    # the seed set matters: with seed 3 the limit is 45 mm/s
    config = EvaluateConfig(
        controllers=("synthetic",), path_controllers=(), tasks=("straight",), preview_study=PreviewStudy(enabled=False)
    )
    with LocalExecutor(workers=1, progress=False, function=fake_run_job) as executor:
        assert leaderboard_rows(run_evaluation(config, executor), {})[0]["top_speed_mm_s"] == "45"


def test_preview_study_rows_and_effective_preview():
    config = EvaluateConfig(
        controllers=("synthetic",),
        tasks=("straight",),
        seeds=(0, 1),
        preview_study=PreviewStudy(controllers=("synthetic",), tasks=("step",), preview_steps=(0, 1, 2), seeds=(0,)),
    )
    with LocalExecutor(workers=1, progress=False, function=fake_run_job) as executor:
        rows = preview_rows(run_evaluation(config, executor), dict.fromkeys(PROVENANCE_COLUMNS, "x"))
    assert [r["preview_steps"] for r in rows] == ["0", "1", "2"]
    assert {r["effective_preview_speed"] for r in rows} == {"0"}  # the fake ignores N_p
    assert rows[0]["has_maximum_effective_preview"] == "yes"
    assert set(rows[0]) == set(PREVIEW_STUDY.columns)  # every value lands in a CSV column


def test_rows_fill_exactly_their_schemas():
    config = EvaluateConfig(controllers=("synthetic",), tasks=("step",), preview_study=PreviewStudy(enabled=False))
    with LocalExecutor(workers=1, progress=False, function=fake_run_job) as executor:
        results = run_evaluation(config, executor)
    stamp = dict.fromkeys(PROVENANCE_COLUMNS, "x")
    assert set(with_limits(leaderboard_rows(results, stamp), None)[0]) == set(LEADERBOARD.columns)  # limit: on output
    assert set(sweep_rows(results, stamp)[0]) == set(SWEEP.columns)


@pytest.mark.parametrize(
    ("speeds", "rms", "expected"),
    [
        ([20, 30, 40, 40, 40], [5.0, 3.0, 2.0, 2.01, 2.0], ("2", "2")),
        ([20, 58, 51, 51, 51], [5.0, 1.83, 1.8, 1.8, 1.8], ("2", "1")),
        ([20, 30, 40, 50, 60], [5.0, 4.0, 3.0, 2.0, 1.0], ("4", "4")),
        ([62, 63, 62, 62, 62], [1.0, 1.0, 1.0, 1.0, 1.0], ("0", "0")),
    ],
)
def test_effective_preview_is_the_start_of_the_final_plateau(speeds, rms, expected):
    group = [
        {"preview_steps": str(n), "top_speed_mm_s": str(v), "rms_force_error_n": str(r)}
        for n, (v, r) in enumerate(zip(speeds, rms, strict=True))
    ]
    assert effective_preview(group) == expected
