"""The figures stage: CLI help and a run on a tiny results folder, with the config of its command line."""

import copy

from figure_spy import lines, texts

from predictive_pointing import cli
from predictive_pointing.figures._common import label

import tiny_results as _tiny


def test_help(capsys):
    try:
        cli.main(["figures", "--help"])
    except SystemExit as exc:
        assert exc.code == 0
    assert "--results-dir" in capsys.readouterr().out


def test_cli_run(tmp_path, saved_figures):
    import json

    from predictive_pointing.figures.make_all import FIGURES

    results, index = _tiny.build_tiny_results(tmp_path / "res")
    out = tmp_path / "res" / "figures"
    # settings that differ from the defaults, so the figures show the config reached them
    cfg = copy.deepcopy(_tiny.CFG)
    cfg["figures"]["showcase_after_min"] = 50  # closest test segment: s1 (60 min after s0), not s2
    cfg["control"]["mirror"] = {"f_hz": 150.0, "zeta": 0.5}
    cfg["diagnostics"]["fmax_hz"] = 120.0
    rc = cli.main(["figures", "--config", json.dumps(cfg), "--results-dir", str(results),
                   "--index", str(index), "--out-dir", str(out)])
    assert rc == 0
    _tiny.check_images([out / f"{n}.{e}" for n in FIGURES for e in ("png", "pdf")])
    assert set(saved_figures) == set(FIGURES)
    figs = saved_figures
    assert figs["trajectories"].get_suptitle() == "Beam-centre trajectories (segment s1, 1.00 h after training)"
    assert figs["mirror_step"].axes[0].get_title() == "Mirror step response (f = 150 Hz, ζ = 0.5)"
    for name in ("psd_log", "psd_linear", "cumulative_rms", "failure_spectra"):
        ax = figs[name].axes[0]
        assert ax.get_xlim() == (0.0, 120.0), name
        assert max(ln.get_xdata()[-1] for ln in lines(ax)) <= 120.0, name
    assert [ln.get_label() for ln in lines(figs["trajectories"].axes[0])] == [
        label("raw"), label("traditional"), label("patchmlp")]
    assert "SYNTHETIC DATA (PHELIX twin)" in texts(figs["bode"])
