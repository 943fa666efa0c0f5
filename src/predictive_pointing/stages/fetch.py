"""``predictive-pointing fetch``: download the RODARE record of ``data.rodare`` into a folder.

Every file's md5 is verified, files already present and intact are kept, archives are
extracted, and ``<dest>/manifest.json`` lists what was fetched (see :mod:`..data.rodare`).
"""

from __future__ import annotations

import logging
from pathlib import Path

from .. import config as _config
from ..errors import ConfigError

log = logging.getLogger(__name__)


def add_parser(subparsers) -> None:
    """Register the ``fetch`` subcommand."""
    parser = subparsers.add_parser(
        "fetch",
        help="download the RODARE dataset record (md5-verified, resumable)",
        description=(
            "Download every file of the RODARE record named by data.rodare (url, record, timeout_s, "
            "retries) into --dest, verify each md5, extract zip/tar archives into --dest/<stem>/ and "
            "write --dest/manifest.json. Files already present with the right md5 are not fetched again."
        ),
    )
    _config.add_config_argument(parser)
    parser.add_argument("--dest", required=True, metavar="DIR", help="download folder (created if missing)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars (for logs)")
    parser.set_defaults(func=run)


def run(args) -> int:
    """CLI entry: load the config, fetch, report."""
    cfg = _config.load_config(args.config)
    paths = main(cfg, args.dest, progress=not args.no_progress)
    print(f"fetched {len(paths)} data file(s) into {args.dest}")
    return 0


def main(cfg: dict, dest, *, progress: bool = True, backoff_s: float = 1.0) -> list[Path]:
    """Fetch ``cfg["data"]["rodare"]`` (url, record, timeout_s, retries) into ``dest``.

    ``cfg`` is the validated config (:func:`config.load_config`, as :func:`run` loads it;
    the schema fills every ``data.rodare`` key). It is not loaded here, so a config without
    the section is an error rather than a download of the schema's default record.
    """
    from ..data.rodare import fetch_record

    try:
        section = cfg["data"]["rodare"]
        url, record = section["url"], section["record"]
        timeout, retries = float(section["timeout_s"]), int(section["retries"])
    except (KeyError, TypeError) as exc:
        raise ConfigError(f"config: data.rodare needs url, record, timeout_s and retries for fetch (missing {exc}; "
                          "load the config through config.load_config)") from None
    paths = fetch_record(
        url,
        record,
        dest,
        timeout=timeout,
        retries=retries,
        backoff_s=backoff_s,
        progress=progress,
    )
    log.info("record %s from %s: %d data file(s) in %s", record, url, len(paths), dest)
    return paths
