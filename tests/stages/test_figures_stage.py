"""The figures stage: CLI help and a run on a tiny results folder."""


from predictive_pointing import cli

import tiny_results as _tiny


def test_help(capsys):
    try:
        cli.main(["figures", "--help"])
    except SystemExit as exc:
        assert exc.code == 0
    assert "--results-dir" in capsys.readouterr().out


def test_cli_run(tmp_path):
    import json

    from predictive_pointing.figures.make_all import FIGURES

    results, index = _tiny.build_tiny_results(tmp_path / "res")
    out = tmp_path / "res" / "figures"
    rc = cli.main(["figures", "--config", json.dumps(_tiny.CFG), "--results-dir", str(results),
                   "--index", str(index), "--out-dir", str(out)])
    assert rc == 0
    _tiny.check_images([out / f"{n}.{e}" for n in FIGURES for e in ("png", "pdf")])
