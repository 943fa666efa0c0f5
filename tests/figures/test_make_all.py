"""make_all.make_figures on a tiny results folder (tests/helpers/tiny_results.py)."""

from tiny_results import CFG, build_tiny_results, check_images


def test_make_figures_writes_every_figure(tmp_path):
    from predictive_pointing.figures.make_all import FIGURES, make_figures
    from predictive_pointing.results import showcase_id
    from predictive_pointing.data.segments import read_index

    results, index = build_tiny_results(tmp_path / "res")
    assert showcase_id(read_index(index), 135) == "s2"
    paths = make_figures(results, index, tmp_path / "figs", CFG)
    names = {p.name for p in paths}
    assert names == {f"{n}.{ext}" for n in FIGURES for ext in ("png", "pdf")}
    check_images(paths)


def test_figures_work_without_the_patchmlp(tmp_path, caplog):
    """predictors: [persistence] (no Patch-MLP): the paper's figures compare the first predictive PID."""
    import logging

    from predictive_pointing.figures.make_all import FIGURES, make_figures

    results, index = build_tiny_results(tmp_path / "res", controllers=["traditional", "persistence", "oracle"])
    cfg = {**CFG, "predictors": ["persistence"], "metrics": {"paper_controller": "patchmlp"}}
    with caplog.at_level(logging.WARNING):
        paths = make_figures(results, index, tmp_path / "figs", cfg)
    assert "comparing 'persistence' instead" in caplog.text
    assert {p.name for p in paths} == {f"{n}.{ext}" for n in FIGURES for ext in ("png", "pdf")}
