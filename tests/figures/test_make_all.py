"""make_all.make_figures on a tiny results folder (tests/helpers/tiny_results.py)."""

from tiny_results import CFG, build_tiny_results, check_images


def test_make_figures_writes_every_figure(tmp_path):
    from predictive_pointing.figures.make_all import FIGURES, make_figures, showcase_id
    from predictive_pointing.data.segments import read_index

    results, index = build_tiny_results(tmp_path / "res")
    assert showcase_id(read_index(index), 135) == "s2"
    paths = make_figures(results, index, tmp_path / "figs", CFG)
    names = {p.name for p in paths}
    assert names == {f"{n}.{ext}" for n in FIGURES for ext in ("png", "pdf")}
    check_images(paths)
