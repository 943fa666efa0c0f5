"""The allocator keeps freed memory: a large array allocated again faults in no new pages."""

import os
import platform
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

GLIBC = platform.system() == "Linux" and platform.libc_ver()[0] == "glibc"
THP = Path("/sys/kernel/mm/transparent_hugepage/enabled")
#: with transparent huge pages always on, a 7 MB array faults a few 2 MB pages: the counts below mean little
HUGE_ALWAYS = THP.exists() and "[always]" in THP.read_text()

# minor page faults of 40 rounds of three 7 MB arrays, filled then freed (a stage's temporaries), before and
# after the call: by default glibc gives memory back (above its trim threshold, twice the largest array
# freed), so later rounds fault in fresh pages (measured: ~50000 faults, 9 rounds' worth, then 0)
PROBE = textwrap.dedent(
    """
    import resource, sys
    import numpy as np
    from predictive_pointing.allocator import keep_freed_memory

    def faults():
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        for _ in range(40):
            arrays = [np.empty(7 << 17) for _ in range(3)]  # 7 MB each
            for a in arrays:
                a.fill(1.0)
            del arrays, a
        return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before

    plain = faults()
    kept = keep_freed_memory()
    faults()  # the heap grows once
    print(plain, kept, faults())
    """
)


def probe(**env):
    full = {k: v for k, v in os.environ.items() if k not in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_",
                                                               "GLIBC_TUNABLES")}
    full.update(env)
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=full, check=True)
    plain, kept, after = out.stdout.split()
    return int(plain), kept == "True", int(after)


@pytest.mark.skipif(not GLIBC or HUGE_ALWAYS, reason="glibc's mallopt, 4 kB pages")
def test_freed_arrays_are_reused_without_page_faults():
    plain, kept, after = probe()
    assert kept
    assert plain >= 5 * 5376  # rounds fault in their 21 MB again (5376 pages of 4 kB)
    assert after < plain / 20  # reused: (almost) none


@pytest.mark.skipif(not GLIBC or HUGE_ALWAYS, reason="glibc's mallopt, 4 kB pages")
def test_a_users_own_allocator_setting_is_left_alone():
    plain, kept, after = probe(MALLOC_TRIM_THRESHOLD_="131072")
    assert not kept
    assert after > plain / 2  # nothing changed


def test_the_cli_sets_it_for_every_stage(monkeypatch):
    from predictive_pointing import cli

    calls = []
    monkeypatch.setattr(cli, "keep_freed_memory", lambda: calls.append(1) or True)
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    assert calls == [1]


def test_which_environment_counts_as_the_users_setting():
    from predictive_pointing.allocator import user_sets_allocator

    assert not user_sets_allocator({})
    assert user_sets_allocator({"MALLOC_MMAP_THRESHOLD_": "65536"})
    assert user_sets_allocator({"GLIBC_TUNABLES": "glibc.rtld.nns=2:glibc.malloc.trim_threshold=0"})
    assert not user_sets_allocator({"GLIBC_TUNABLES": "glibc.rtld.nns=2"})  # not the allocator


def test_off_glibc_nothing_is_set(monkeypatch):
    from predictive_pointing import allocator

    monkeypatch.setattr(allocator.platform, "libc_ver", lambda: ("musl", "1.2"))
    assert allocator.keep_freed_memory() is False
