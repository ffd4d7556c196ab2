"""``rd2 compare``: statistics, input checks, and a two-seed tiny-budget comparison end to end (resumable)."""

from __future__ import annotations

import csv

import pytest
import yaml

from sb3_rd2.cli import main
from sb3_rd2.common.stats import wilson_interval
from sb3_rd2.compare import band, plan, summary_table

TINY = {
    "ddpg": {"policy": "MlpPolicy", "learning_starts": 50, "batch_size": 16, "policy_kwargs": "dict(net_arch=[16])"},
    "apex_ddpg": {
        "policy": "MlpPolicy",
        "n_envs": 2,
        "learning_starts": 50,
        "batch_size": 16,
        "n_step": 3,
        "policy_kwargs": "dict(net_arch=[16])",
    },
}


@pytest.fixture
def config_dir(tmp_path):
    folder = tmp_path / "configs"
    folder.mkdir()
    for algo, entry in TINY.items():
        (folder / f"{algo}.yml").write_text(yaml.safe_dump({"Pendulum-v1": entry}))
    return folder


def test_band_and_table_from_rows():
    rows = [
        {"algo": "a", "seed": seed, "timesteps": steps, "mean_return": float(seed + steps), "success_rate": rate,
         "n_episodes": 10}
        for seed, rate in ((0, 0.2), (1, 0.4))
        for steps in (10, 20)
    ]  # fmt: skip
    points = band(rows, "mean_return")["a"]
    assert [point[0] for point in points] == [10, 20]
    assert points[1][1] == pytest.approx(20.5)
    table = summary_table(rows, "X-v0")
    low, high = wilson_interval(6, 20)
    assert f"| a | 2 | 20 | 0.30 [{low:.2f}, {high:.2f}] | 20 |" in table


@pytest.mark.parametrize(
    "algos, message",
    [
        (["ddpg", "sac9"], "unknown algorithm 'sac9'"),
        (["ddpg", "ddpg"], "must not repeat"),
        (["scripted"], "'scripted' needs an assembly env"),
        ([], "at least one"),
    ],
)
def test_bad_input_fails_before_training(tmp_path, config_dir, algos, message):
    with pytest.raises(ValueError, match=message):
        plan("Pendulum-v1", algos, 2, 100, tmp_path / "out", config_dir=config_dir)
    assert not (tmp_path / "out").exists()


def test_unknown_key_in_one_config_stops_all_runs(tmp_path, config_dir, capsys):
    (config_dir / "apex_ddpg.yml").write_text(yaml.safe_dump({"Pendulum-v1": {**TINY["apex_ddpg"], "nstep": 3}}))
    argv = ["compare", "--env", "Pendulum-v1", "--algos", "ddpg", "apex_ddpg", "--seeds", "2", "--timesteps", "100"]
    assert main([*argv, "--config-dir", str(config_dir), "--out", str(tmp_path / "out")]) == 2
    assert "unknown hyperparameter(s) for apex_ddpg: 'nstep'" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_two_seed_comparison_end_to_end_and_resume(tmp_path, config_dir, capsys):
    out = tmp_path / "out"
    argv = ["compare", "--env", "Pendulum-v1", "--algos", "ddpg", "apex_ddpg", "--seeds", "2", "--timesteps", "200"]
    argv += ["--eval-freq", "100", "--eval-episodes", "1", "--jobs", "2", "--config-dir", str(config_dir), "--out", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "| ddpg | 2 | 200 |" in printed and "| apex_ddpg | 2 | 200 |" in printed

    with (out / "curves.csv").open() as file:
        rows = list(csv.DictReader(file))
    assert {(row["algo"], row["seed"]) for row in rows} == {(a, s) for a in TINY for s in ("0", "1")}
    assert sorted({int(float(row["timesteps"])) for row in rows}) == [100, 200]
    assert len(rows) == 2 * 2 * 2
    assert (out / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = (out / "summary.md").read_text()
    assert "n/a (no is_success)" in table  # Pendulum reports no success; the table says so instead of inventing one

    # Rerun: every run is finished, nothing is trained again and the outputs are the same.
    models = sorted(out.glob("*/seed_*/model.zip"))
    assert len(models) == 4
    mtimes = [path.stat().st_mtime_ns for path in models]
    assert main(argv) == 0
    assert [path.stat().st_mtime_ns for path in models] == mtimes
    assert (out / "summary.md").read_text() == table


@pytest.mark.slow
def test_baselines_are_evaluated_not_trained_and_added_on_assembly_envs(tmp_path):
    from sb3_rd2.compare import compare

    result = compare("rd2_envs/PegInHole-L2-v0", ["scripted"], seeds=1, timesteps=1000, out_dir=tmp_path, jobs=1)
    with result["csv"].open() as file:
        rows = list(csv.DictReader(file))
    for policy in ("scripted", "open-loop"):  # open-loop is added: every comparison shows both baselines
        mine = [row for row in rows if row["algo"] == policy]
        assert [int(float(row["timesteps"])) for row in mine] == [0, 1000]  # a flat line over the budget
        assert mine[0]["success_rate"] == mine[1]["success_rate"] and int(float(mine[0]["n_episodes"])) == 20
        assert f"| {policy} | 1 | 1000 |" in result["markdown"]
        assert not list(tmp_path.glob(f"{policy}/seed_0/*.zip"))
    # level 2 discriminates: the scripted controller assembles, the best open-loop policy does not
    rate = {row["algo"]: float(row["success_rate"]) for row in rows}
    assert rate["scripted"] >= 0.5 and rate["open-loop"] <= 0.2, rate
    assert "n/a" not in result["markdown"]


def test_variants_are_learners_of_their_own_with_the_values_on_top(tmp_path, config_dir):
    runs = plan(
        "Pendulum-v1", ["ddpg"], 2, 100, tmp_path / "out", config_dir=config_dir,
        hyperparams={"batch_size": 8}, variants=[("ddpg-tau1", "ddpg", {"tau": 1.0}), ("big", "ddpg", {"batch_size": 64})],
    )  # fmt: skip
    by_label = {}
    for spec in runs:
        by_label.setdefault(spec.label, []).append(spec)
    assert sorted(by_label) == ["big", "ddpg", "ddpg-tau1"]
    assert all(len(specs) == 2 for specs in by_label.values())
    assert {spec.algo for spec in runs} == {"ddpg"}
    assert by_label["ddpg"][0].hyperparams["batch_size"] == 8 and "tau" not in by_label["ddpg"][0].hyperparams
    assert by_label["ddpg-tau1"][1].hyperparams["tau"] == 1.0 and by_label["ddpg-tau1"][1].hyperparams["batch_size"] == 8
    assert by_label["big"][0].hyperparams["batch_size"] == 64  # the variant's value wins over the shared one
    assert by_label["big"][1].run_dir == tmp_path / "out" / "big" / "seed_1"


@pytest.mark.parametrize(
    "variants, message",
    [
        ([("ddpg", "ddpg", {})], "must not repeat"),
        ([("scripted", "ddpg", {})], "non-empty folder name"),
        ([("a/b", "ddpg", {})], "non-empty folder name"),
        ([("x", "scripted", {})], "take no hyperparameters"),
        ([("x", "ddpg", {"nstep": 3})], "unknown hyperparameter"),
    ],
)
def test_bad_variants_fail_before_training(tmp_path, config_dir, variants, message):
    with pytest.raises(ValueError, match=message):
        plan("Pendulum-v1", ["ddpg"], 1, 100, tmp_path / "out", config_dir=config_dir, variants=variants)
    assert not (tmp_path / "out").exists()


def test_baselines_take_the_shared_env_kwargs(tmp_path):
    runs = plan(
        "rd2_envs/PegInHole-L2-v0", ["scripted"], 1, 100, tmp_path, hyperparams={"env_kwargs": {"sensor_bias": [0, 0]}}
    )
    assert {spec.label for spec in runs} == {"scripted", "open-loop"}
    assert all(spec.env_kwargs == {"sensor_bias": [0, 0]} for spec in runs)


def test_variant_json_that_is_not_an_object_is_named(tmp_path, capsys):
    argv = ["compare", "--env", "Pendulum-v1", "--algos", "ddpg", "--timesteps", "100", "--out", str(tmp_path / "o")]
    assert main([*argv, "--variant", "x", "ddpg", "[1, 2]"]) == 2
    assert "--variant: must be a JSON object" in capsys.readouterr().err


def test_plot_panels_draws_one_row_per_panel_with_rates_kept_in_range(tmp_path, monkeypatch):
    import matplotlib.axes

    from sb3_rd2.compare import plot_panels

    def rows(algo, rates):
        return [
            {"algo": algo, "seed": seed, "timesteps": float(t), "mean_return": -t, "success_rate": rate}
            for seed, rate in enumerate(rates)
            for t in (10, 20)
        ]

    bands = []
    fill = matplotlib.axes.Axes.fill_between

    def recording_fill(self, x, low, high, **kwargs):
        bands.append((low, high))
        return fill(self, x, low, high, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "fill_between", recording_fill)
    panels = [("A", rows("rd2", [0.0, 0.1, 0.9])), ("B", rows("rd2", [0.0, 0.0, 0.05]) + rows("scripted", [1.0, 1.0, 0.9]))]
    plot_panels(panels, tmp_path / "lc.png")
    assert (tmp_path / "lc.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(bands) == 2 * 1 + 2 * 2  # a band per curve and metric: one curve in A, two in B
    # per panel the returns' bands, then the rates': A's rate is the second band, B's the last two
    rate_bands = [bands[1], bands[4], bands[5]]
    assert all(min(lo) >= 0.0 and max(hi) <= 1.0 for lo, hi in rate_bands)
    assert any(min(lo) == 0.0 for lo, _hi in rate_bands)  # the clipped t band of 0.0 / 0.1 / 0.9


def test_plot_panels_gives_a_label_one_colour_in_every_panel(tmp_path, monkeypatch):
    import matplotlib.axes

    from sb3_rd2.compare import BASELINE_COLOURS, plot_panels
    from sb3_rd2.evaluation import BASELINES

    assert set(BASELINE_COLOURS) == set(BASELINES)

    def rows(algo):
        return [{"algo": algo, "seed": 0, "timesteps": float(t), "mean_return": -t, "success_rate": 0.5} for t in (1, 2)]

    drawn = []
    plot = matplotlib.axes.Axes.plot

    def recording_plot(self, *args, **kwargs):
        drawn.append((kwargs["label"], kwargs["color"]))
        return plot(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "plot", recording_plot)
    # B draws the curves in another order, and has one that A lacks
    panels = [("A", rows("rd2") + rows("apex_ddpg") + rows("scripted")), ("B", rows("scripted") + rows("ppo") + rows("rd2"))]
    plot_panels(panels, tmp_path / "lc.png")
    colours: dict[str, set] = {}
    for label, colour in drawn:
        colours.setdefault(label, set()).add(colour)
    assert all(len(used) == 1 for used in colours.values()), colours
    assert len({next(iter(used)) for used in colours.values()}) == 4  # and no two labels share one


def test_plot_panels_draws_a_baseline_to_the_panels_last_step(tmp_path, monkeypatch):
    """A baseline measured beside a shorter run is held at its value across the panel: it does not learn."""
    import matplotlib.axes

    from sb3_rd2.compare import plot_panels

    def rows(algo, steps, rate):
        return [{"algo": algo, "seed": 0, "timesteps": float(t), "mean_return": -1.0, "success_rate": rate} for t in steps]

    drawn = {}
    plot = matplotlib.axes.Axes.plot

    def recording_plot(self, x, y, **kwargs):
        drawn.setdefault(kwargs["label"], []).append((list(x), list(y)))
        return plot(self, x, y, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "plot", recording_plot)
    panel = rows("rd2", (10, 20, 30, 40), 0.5) + rows("scripted", (0, 20), 0.8) + rows("open-loop", (0, 40), 0.0)
    plot_panels([("A", panel)], tmp_path / "lc.png")
    assert drawn["scripted"][1] == ([0.0, 20.0, 40.0], [0.8, 0.8, 0.8])  # the success panel: held to 40
    assert drawn["open-loop"][1] == ([0.0, 40.0], [0.0, 0.0])  # already spans it: unchanged
    assert drawn["rd2"][1][0] == [10.0, 20.0, 30.0, 40.0]  # a learner is drawn where it was evaluated only


def test_workers_end_when_the_command_that_started_them_is_killed(tmp_path):
    """A killed `rd2 compare` must not leave its workers training into the run folders."""
    import os
    import signal
    import subprocess
    import sys
    import textwrap
    import time

    script = textwrap.dedent(
        """
        import multiprocessing, os, sys, time
        from concurrent.futures import ProcessPoolExecutor
        from sb3_rd2.compare import exit_with_parent

        if __name__ == "__main__":
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(1, mp_context=context, initializer=exit_with_parent,
                                     initargs=(os.getpid(), 0.1)) as pool:
                print(pool.submit(os.getpid).result(), flush=True)
                pool.submit(time.sleep, 120)
                time.sleep(120)
        """
    )
    (tmp_path / "parent.py").write_text(script)
    parent = subprocess.Popen([sys.executable, str(tmp_path / "parent.py")], stdout=subprocess.PIPE, text=True)
    worker = int(parent.stdout.readline())
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:
        try:
            os.kill(worker, 0)
        except ProcessLookupError:
            break
        with open(f"/proc/{worker}/stat") as stat:  # a zombie has exited
            if stat.read().split(")")[-1].split()[0] == "Z":
                break
        time.sleep(0.2)
    else:
        os.kill(worker, signal.SIGKILL)
        raise AssertionError("the worker outlived the killed parent by 15 s")


def test_each_run_continues_its_own_trained_agent(tmp_path, config_dir):
    from stable_baselines3 import DDPG

    for label, seed in (("ddpg", 0), ("ddpg", 1), ("wide", 0), ("wide", 1)):
        folder = tmp_path / "previous" / label / f"seed_{seed}"
        folder.mkdir(parents=True)
        DDPG("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[16])).save(folder / "model.zip")
    template = str(tmp_path / "previous" / "{label}" / "seed_{seed}" / "model.zip")
    runs = plan("Pendulum-v1", ["ddpg"], 2, 100, tmp_path / "out", config_dir=config_dir,
                variants=[("wide", "ddpg", {"batch_size": 8})], trained_agent=template)  # fmt: skip
    assert {(spec.label, spec.trained_agent) for spec in runs} == {
        (label, tmp_path / "previous" / label / f"seed_{seed}" / "model.zip")
        for label in ("ddpg", "wide") for seed in (0, 1)
    }  # fmt: skip
    with pytest.raises(ValueError, match=r"trained_agent: checkpoint '.*seed_2.*' does not exist"):
        plan("Pendulum-v1", ["ddpg"], 3, 100, tmp_path / "out", config_dir=config_dir, trained_agent=template)
    with pytest.raises(ValueError, match=r"only fields are \{label\}, \{algo\} and \{seed\} \(KeyError: 'level'\)"):
        plan("Pendulum-v1", ["ddpg"], 1, 100, tmp_path / "out", config_dir=config_dir, trained_agent="{level}.zip")
