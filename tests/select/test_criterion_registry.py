"""A criterion is one entry in model/criteria.py CRITERIA. Registered as the source would
(here by a sitecustomize module, so that the engine's spawned workers have it too), it is a
--criterion choice, its scores are computed for the fit and every bootstrap draw, and
selection.parquet carries its score, rank and win-rate columns."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

REGISTER = textwrap.dedent("""
    import sas_pipe.model.criteria as mc
    # the fewest effective degrees of freedom: a criterion no other module knows by name
    mc.CRITERIA["simplest"] = mc.Criterion("simplest", "edf_value", lambda s: s.edf, None,
                                           lambda reference, rel: 0.0)
""")


def test_a_registered_criterion_selects_end_to_end(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(REGISTER)
    script = textwrap.dedent(f"""
        import json
        from pathlib import Path
        from sas_pipe.engine import EngineConfig
        from sas_pipe.model.config import CRITERIA, SelectConfig
        from sas_pipe.select.stage import select
        from sas_pipe.testing.synthetic import SyntheticSpec, write_run
        run = Path({str(tmp_path)!r}) / "run"
        lib = write_run(run, SyntheticSpec(), 6, seed=1)
        res = select(run, SelectConfig(abstractions=lib, criterion="simplest", trends=False,
                                       bootstrap_draws=20), EngineConfig(progress=False))
        t = res.selection
        best = {{}}
        for seg in sorted(set(t["segment"])):
            rows = t.filter((t["segment"] == seg) & t["eligible"])
            best[seg] = [rows.sort("edf_value")["abstraction"][0],
                         rows.filter(rows["rank"] == 1)["abstraction"][0],
                         float(rows["win_rate_simplest"].sum())]
        print(json.dumps({{"choices": list(CRITERIA), "criterion": res.criterion,
                          "columns": [c for c in ("rank_simplest", "win_rate_simplest")
                                      if c in t.columns], "best": best}}))
    """)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(site), *filter(None, [os.environ.get("PYTHONPATH")])])}
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120, env=env, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert "simplest" in out["choices"] and out["criterion"] == "simplest"
    assert out["columns"] == ["rank_simplest", "win_rate_simplest"]
    for seg, (lowest, ranked_first, win_sum) in out["best"].items():
        assert ranked_first == lowest, seg          # ranked by the registered score
        assert abs(win_sum - 1.0) < 1e-9, seg       # and drawn in the bootstrap
