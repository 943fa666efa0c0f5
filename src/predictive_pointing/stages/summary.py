"""Stage ``summary``: a data summary a user can look at (per-segment table, training PSD)."""

from __future__ import annotations

from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser(
        "summary",
        help="per-segment duration, Ts, raw RMS and P2V, and the training segment's PSD",
        description=__doc__,
    )
    p.add_argument("--index", required=True, help="prepared index.csv")
    p.add_argument("--out", required=True, help="summary CSV to write")
    p.add_argument("--psd", required=True, help="PSD figure to write (.png; a .pdf is written beside it)")
    p.set_defaults(func=run)


def run(args) -> int:
    main(args.index, args.out, args.psd)
    return 0


def main(index: str | Path, out: str | Path, psd: str | Path) -> None:
    from ..data.statistics import write_summary

    write_summary(index, out, Path(psd).with_suffix(""))
