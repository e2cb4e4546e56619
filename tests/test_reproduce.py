"""reproduce: every experiment of the report into one page (gp_ctc/reproduce.py)."""

from __future__ import annotations

import json

from gp_ctc.scenarios import RunConfig

SMALL = {"n_trajectories": 2, "n_test_trajectories": 1, "sample_dt": 0.05}


def test_reproduce_runs_every_experiment_into_one_report(tmp_path):
    """reproduce (what make demo runs) writes one folder per experiment, summary.json with a row
    each, and index.html linking every metrics.json; its offline fits are the report's model
    (no prior mean), not the library's default."""
    from gp_ctc.reproduce import EXPERIMENTS, reproduce

    config = RunConfig(duration=0.3, replay=False, options=dict(SMALL))
    index = reproduce(tmp_path, config)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary["rows"]) == len(EXPERIMENTS) and summary["robot"] == "planar-2r"
    page = index.read_text()
    for name, m in EXPERIMENTS:
        folder = name if m is None else f"{name}-m{m}"
        assert (tmp_path / folder / "metrics.json").is_file()
        assert f"{folder}/metrics.json" in page
        metrics = json.loads((tmp_path / folder / "metrics.json").read_text())
        if name.startswith("gp-offline"):  # the report's model: the GPs alone
            assert metrics["gp"]["options"]["prior_mean"] == "zero", folder
