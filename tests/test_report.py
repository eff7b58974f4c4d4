"""Reports: heat maps / line plots / ranked CSV from sweep rows, and the Fig. 7 panels."""

from __future__ import annotations

import csv
import math

import pytest

from mjx_walk import cli, report, sweep
from mjx_walk.metrics import Results
from mjx_walk import engine as engine_mod

engine_mod.enable_compilation_cache()

PNG = b"\x89PNG\r\n\x1a\n"


def _metrics(fell: bool, rms: float, t: float) -> dict:
    nan = float("nan")
    return {"walker": 0, "fell": fell, "t_fall": t if fell else -1.0, "diverged": False,
            "time": t, "distance": 0.5 * t, "steps": 3, "steady_steps": 0 if math.isnan(rms) else 2,
            "speed_err_mean": rms / 2, "speed_err_rms": rms, "speed_err_max": rms,
            "speed_max": nan, "speed_min": nan, "step_length_mean": 0.3, "step_length_std": 0.01,
            "push_dir_err_mean_deg": 5.0, "push_dir_err_max_deg": 9.0, "cap_activations": 0,
            "unload_ticks": 0, "unload_longest_s": 0.0, "cost_of_transport": 0.4}


def fake_sweep(tmp_path, text, metric_fn, batch=4):
    """A sweep directory with synthetic rows (no simulation): metric_fn(values, replica) -> dict."""
    spec = sweep.parse_spec(text)
    out = tmp_path / "sw"
    store = sweep.SweepStore(out)
    store.chunks.mkdir(parents=True)
    man = sweep.new_manifest(spec, batch)
    ws = spec.walkers()
    for k in range(math.ceil(len(ws) / batch)):
        part = ws[k * batch:(k + 1) * batch]
        rows = [metric_fn(spec.walker_values(w.index), w.replica) for w in part]
        store.write_chunk(k, sweep.rows_table(spec, part, Results.from_rows(rows), k))
    man["status"] = "complete"
    store.write_manifest(man)
    return spec, out


GRID = '''
replicas = 2
settings = { "scenario.duration" = 2.0 }
[[axis]]
name = "controller.k1"
values = [100.0, 200.0, 300.0]
[[axis]]
name = "controller.k2"
values = [10.0, 20.0]
[[axis]]
name = "scenario.init_speed"
values = [0.3, 0.4]
'''


def grid_metrics(v, replica):
    k1, k2 = v["controller.k1"], v["controller.k2"]
    # k1 = 100 falls (replica 1 later); k1 = 200 survives with the smallest error at k2 = 10
    if k1 == 100.0:
        return _metrics(True, float("nan"), 0.5 + 0.5 * replica)
    fell = k1 == 300.0 and replica == 1
    return _metrics(fell, k1 * k2 / 1e5, 1.2 if fell else 1.999)


def test_report_writes_heat_maps_line_plots_and_ranked_csv(tmp_path, capsys):
    spec, out = fake_sweep(tmp_path, GRID, grid_metrics)
    assert cli.main(["report", str(out), "--top", "3"]) == 0
    printed = capsys.readouterr().out
    rdir = out / "report"
    heats = sorted(p.name for p in rdir.glob("heat_*.png"))
    assert heats == sorted(f"heat_{k}__controller.k1__controller.k2.png"
                           for k in ("survival", "speed_err_abs", "t_fall_mean"))
    lines = sorted(p.name for p in rdir.glob("line__*.png"))
    assert lines == sorted(f"line__{a}.png" for a in spec.axis_names)
    for p in rdir.glob("*.png"):
        assert p.read_bytes()[:8] == PNG and p.stat().st_size > 5000
    with open(rdir / "best.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(spec.points) == 12
    best = rows[0]
    assert (float(best["controller.k1"]), float(best["controller.k2"])) == (200.0, 10.0)
    assert float(best["survival"]) == 1.0 and int(best["walkers"]) == 2
    surv = [float(r["survival"]) for r in rows]
    assert surv == sorted(surv, reverse=True)
    # the k1 = 100 points: nobody survives, no speed error; ties broken by time standing
    assert {r["controller.k1"] for r in rows[-4:]} == {"100.0"} and rows[-1]["speed_err_rms"] == ""
    assert "rank" in printed and "200" in printed and printed.count("\n") >= 5


def test_heat_map_cells_average_the_other_axes(tmp_path):
    spec, out = fake_sweep(tmp_path, GRID, grid_metrics)
    import pyarrow.dataset as ds

    cols = Results.from_arrow(ds.dataset(str(out / "chunks")).to_table()).columns
    cell = {k: report.group_stats(cols, idx) for k, idx in report.groups(cols, ["controller.k1", "controller.k2"])}
    assert cell[(100.0, 10.0)]["survival"] == 0.0 and cell[(100.0, 10.0)]["t_fall_mean"] == pytest.approx(0.75)
    assert cell[(300.0, 20.0)]["survival"] == 0.5 and cell[(300.0, 20.0)]["walkers"] == 4
    assert cell[(200.0, 20.0)]["speed_err_abs"] == pytest.approx(200 * 20 / 1e5 / 2)
    assert math.isnan(cell[(200.0, 20.0)]["t_fall_mean"])  # none fell


def test_one_axis_gives_a_line_plot_and_bad_axis_names_exit_2(tmp_path, capsys):
    text = 'settings = { "scenario.duration" = 2.0 }\n[[axis]]\nname = "controller.k_vf"\nlogspace = [1, 4, 3]\n'
    spec, out = fake_sweep(tmp_path, text, lambda v, r: _metrics(v["controller.k_vf"] > 3, 0.1, 1.0))
    rep = report.sweep_report(out)
    assert [p.name for p in rep.files] == ["line__controller.k_vf.png", "best.csv"]
    assert rep.ranked[0]["survival"] == 1.0 and rep.ranked[-1]["controller.k_vf"] == 4.0
    assert cli.main(["report", str(out), "--x", "controller.kvf"]) == 2
    err = capsys.readouterr().err
    assert "did you mean 'controller.k_vf'" in err and "Traceback" not in err
    assert cli.main(["report", str(tmp_path / "nowhere")]) == 2


# --------------------------------------------------------------------------- spoiled chunks


def _best(out):
    with open(out / "report" / "best.csv") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("spoil", ["truncated", "garbage", "foreign"])
def test_a_bad_chunk_is_named_and_skipped(tmp_path, capsys, spoil):
    """A truncated, garbage or foreign Parquet file in chunks/: named on stderr, the others reported."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    spec, out = fake_sweep(tmp_path, GRID, grid_metrics)  # 24 walkers in 6 chunks of 4
    bad = sweep.SweepStore(out).chunk_path(2)
    if spoil == "truncated":  # a copy cut short
        bad.write_bytes(bad.read_bytes()[: bad.stat().st_size // 2])
    elif spoil == "garbage":
        bad.write_bytes(b"PAR1" + bytes(range(256)) * 8)
    else:  # readable Parquet, but not rows of this sweep
        pq.write_table(pa.table({"x": [1, 2]}), out / "chunks" / "chunk-00099.parquet")
    assert cli.main(["report", str(out)]) == 0
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    named = bad.name if spoil != "foreign" else "chunk-00099.parquet"
    assert f"skipped {out / 'chunks' / named}" in cap.err
    n = 20 if spoil != "foreign" else 24
    assert f"{n} walkers" in cap.out
    rows = _best(out)
    assert sum(int(r["walkers"]) for r in rows) == n
    if spoil != "foreign":
        assert "(partial: 20 of 24 walkers finished)" in cap.out


def test_a_duplicate_chunk_is_not_counted_twice(tmp_path, capsys):
    """A stray copy of a chunk (the same walker ids twice) is named and left out."""
    import shutil

    spec, out = fake_sweep(tmp_path, GRID, grid_metrics)
    assert cli.main(["report", str(out)]) == 0
    clean = _best(out)
    capsys.readouterr()
    # copies that sort before and after the original; one under another chunk's name would be
    # caught the same way (its walker ids are already read)
    shutil.copy(sweep.SweepStore(out).chunk_path(0), out / "chunks" / "chunk-00000 (copy).parquet")
    shutil.copy(sweep.SweepStore(out).chunk_path(3), out / "chunks" / "chunk-00003.parquet.bak.parquet")
    assert cli.main(["report", str(out)]) == 0
    cap = capsys.readouterr()
    assert "24 walkers" in cap.out and "partial" not in cap.out
    assert "chunk-00000 (copy).parquet: duplicate: walkers 0-3 (4) already read from chunk-00000.parquet" in cap.err
    assert "chunk-00003.parquet.bak.parquet: duplicate: walkers 12-15 (4) already read from chunk-00003.parquet" in cap.err
    assert _best(out) == clean  # same ranking, same counts per point
    assert sweep.read_rows(out).num_rows == 24


def test_sweep_rows_and_labelled_dirs_for_the_comparison_scripts(tmp_path, parquet_cols):
    """sweep_rows gives a committed sweep's checked manifest and the rows pyarrow reads straight
    from its chunks, and refuses a directory that is not a sweep's; labelled_dirs splits
    LABEL=DIR (a DIR may hold '=') and refuses an argument without one."""
    from pathlib import Path

    from mjx_walk.report import ReportError, labelled_dirs, sweep_rows

    d = Path(__file__).resolve().parents[1] / "docs" / "results" / "robust_gpu_20261223" / "robust_slope_tuned"
    man, cols = sweep_rows(d)
    assert man["axes"] == ["scenario.variation.slope"]
    assert cols == parquet_cols(d)
    with pytest.raises(ReportError, match="manifest"):
        sweep_rows(tmp_path)
    assert labelled_dirs(["a=runs/x", "b=runs/y=2"]) == [("a", "runs/x"), ("b", "runs/y=2")]
    with pytest.raises(ReportError, match="LABEL=DIR"):
        labelled_dirs(["runs/x"])
