"""Fixtures shared by every test package (helpers for command-line tests: tests/clitools.py)."""

import os
import subprocess

import pytest


@pytest.fixture
def umask_027():
    """Run under umask 027 (not the usual 022), so modes show the umask was applied."""
    old = os.umask(0o027)
    yield
    os.umask(old)


@pytest.fixture
def small_disk(tmp_path):
    """mount(size_kb, read_only=False) -> a fresh tmpfs folder of that size (a full or read-only
    disk for fault tests); skips where mounting is not allowed. Unmounted afterwards."""
    mounted = []

    def mount(size_kb, read_only=False):
        target = tmp_path / f"disk{len(mounted)}"
        target.mkdir()
        opts = f"size={int(size_kb)}k"
        if subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(target)],
                          capture_output=True).returncode != 0:
            pytest.skip("cannot mount a tmpfs here (needs root)")
        mounted.append(target)
        if read_only:
            subprocess.run(["mount", "-o", "remount,ro", str(target)], check=True)
        return target

    yield mount
    for target in mounted:
        subprocess.run(["umount", "-l", str(target)], capture_output=True)
