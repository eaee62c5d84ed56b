"""``make test``'s Cortex-M check gets its cross compiler honestly: already installed -> nothing;
missing and root -> ``apt-get install -y gcc-arm-none-eabi``; missing and not root -> one line
naming the package and the command to run, and a non-zero exit (no sudo prompt, no apt error).

The scripts run with a PATH of fakes only (``id``, ``apt-get``, the compiler), so the tests do
not depend on, or change, what this machine has installed."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.firmware.c_build import C_DIR

ENSURE = C_DIR / "arm" / "ensure_toolchain.sh"
CHECK = C_DIR / "arm" / "check_device_build.sh"
SH = shutil.which("sh") or "/bin/sh"


def _fake(bin_dir: Path, name: str, body: str) -> None:
    path = bin_dir / name
    path.write_text(f"#!{SH}\n{body}\n")
    path.chmod(0o755)


@pytest.fixture
def machine(tmp_path):
    """A fake machine: ``setup(uid, compiler, apt)`` fills its bin folder; ``run(script)`` runs a script on it."""
    bin_dir, log = tmp_path / "bin", tmp_path / "apt.log"
    bin_dir.mkdir()

    def setup(uid: int, compiler: bool, apt: str | None = "ok"):
        _fake(bin_dir, "id", f'[ "$1" = "-u" ] && echo {uid}')
        if compiler:
            _fake(bin_dir, "arm-none-eabi-gcc", "exit 0")
        if apt is not None:
            # A successful install puts the compiler on PATH, as the Debian package does.
            install = (f'printf "#!{SH}\\nexit 0\\n" > "{bin_dir}/arm-none-eabi-gcc"; /bin/chmod 755 "{bin_dir}/arm-none-eabi-gcc"'
                       if apt == "ok" else 'echo "E: Unable to locate package gcc-arm-none-eabi" >&2; exit 100')
            _fake(bin_dir, "apt-get", f'echo "$@" >> "{log}"\ncase "$*" in *install*) {install};; esac\nexit 0')
        for tool in ("dirname", "mkdir", "sh"):  # what check_device_build.sh runs before the toolchain check
            os.symlink(shutil.which(tool), bin_dir / tool)

    def run(script: Path, *args: str) -> subprocess.CompletedProcess:
        env = {"PATH": str(bin_dir), "HOME": str(tmp_path)}
        return subprocess.run([SH, str(script), *args], capture_output=True, text=True, env=env, timeout=30)

    def apt_calls() -> list[str]:
        return log.read_text().splitlines() if log.exists() else []

    return setup, run, apt_calls


def test_installed_compiler_means_nothing_to_do(machine):
    setup, run, apt_calls = machine
    setup(uid=1000, compiler=True)
    r = run(ENSURE)
    assert (r.returncode, r.stdout, r.stderr) == (0, "", "")
    assert apt_calls() == []


def test_missing_and_root_installs_with_apt_get(machine):
    setup, run, apt_calls = machine
    setup(uid=0, compiler=False)
    r = run(ENSURE)
    assert r.returncode == 0, r.stderr
    assert r.stdout == "check_device_build: arm-none-eabi-gcc missing, installing gcc-arm-none-eabi with apt-get\n"
    assert apt_calls()[0] == "update -qq"
    assert apt_calls()[1].startswith("install -y") and apt_calls()[1].endswith(" gcc-arm-none-eabi")


def test_missing_and_not_root_is_one_line_and_a_failure(machine):
    setup, run, apt_calls = machine
    setup(uid=1000, compiler=False)
    r = run(ENSURE)
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr == ("check_device_build: arm-none-eabi-gcc is missing: install the Debian package "
                        "gcc-arm-none-eabi as root (sudo apt-get install -y gcc-arm-none-eabi), then run make test again\n")
    assert apt_calls() == []  # no sudo, no apt-get as a normal user


def test_missing_without_apt_get_names_the_toolchain(machine):
    setup, run, _ = machine
    setup(uid=0, compiler=False, apt=None)
    r = run(ENSURE)
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1 and "Arm GNU toolchain (arm-none-eabi-gcc)" in r.stderr
    assert "make test-python" in r.stderr


def test_a_failed_install_is_one_line_of_ours_after_apt_says_why(machine):
    setup, run, _ = machine
    setup(uid=0, compiler=False, apt="fail")
    r = run(ENSURE)
    assert r.returncode == 1
    assert r.stderr.splitlines() == ["E: Unable to locate package gcc-arm-none-eabi",
                                     "check_device_build: apt-get install -y gcc-arm-none-eabi failed (see above); "
                                     "install it by hand, then run make test again"]


def test_the_device_check_stops_at_the_missing_toolchain(machine, tmp_path):
    setup, run, apt_calls = machine
    setup(uid=1000, compiler=False)
    r = run(CHECK, str(tmp_path / "out"))
    assert r.returncode == 1 and apt_calls() == []
    assert r.stderr.splitlines() == ["check_device_build: arm-none-eabi-gcc is missing: install the Debian package "
                                     "gcc-arm-none-eabi as root (sudo apt-get install -y gcc-arm-none-eabi), then run "
                                     "make test again"]


@pytest.fixture
def two_tools(tmp_path):
    """A fake machine for ``ensure_toolchain.sh arm-none-eabi-gcc qemu-system-arm``: ``setup(uid,
    have)`` puts the tools in ``have`` on PATH; apt-get's install puts the named package's tool there."""
    bin_dir, log = tmp_path / "bin", tmp_path / "apt.log"
    bin_dir.mkdir()
    tool_of = {"gcc-arm-none-eabi": "arm-none-eabi-gcc", "qemu-system-arm": "qemu-system-arm"}

    def setup(uid: int, have: tuple[str, ...] = ()):
        _fake(bin_dir, "id", f'[ "$1" = "-u" ] && echo {uid}')
        for tool in have:
            _fake(bin_dir, tool, "exit 0")
        cases = "".join(f'*" {pkg}") printf "#!{SH}\\nexit 0\\n" > "{bin_dir}/{tool}"; /bin/chmod 755 "{bin_dir}/{tool}";; '
                        for pkg, tool in tool_of.items())
        _fake(bin_dir, "apt-get", f'echo "$@" >> "{log}"\ncase " $*" in {cases} esac\nexit 0')

    def run(*tools: str) -> subprocess.CompletedProcess:
        env = {"PATH": str(bin_dir), "HOME": str(tmp_path)}
        return subprocess.run([SH, str(ENSURE), *tools], capture_output=True, text=True, env=env, timeout=30)

    def installs() -> list[str]:
        return [c for c in (log.read_text().splitlines() if log.exists() else []) if c.startswith("install")]

    return setup, run, installs


def test_make_test_installs_the_emulator_without_its_recommends(two_tools):
    setup, run, installs = two_tools
    setup(uid=0, have=("arm-none-eabi-gcc",))
    r = run("arm-none-eabi-gcc", "qemu-system-arm")
    assert r.returncode == 0, r.stderr
    assert r.stdout == "check_device_build: qemu-system-arm missing, installing qemu-system-arm with apt-get\n"
    # the GTK display and other boards' firmware are recommends: not needed for a headless board
    assert installs() == ["install -y -qq -o DPkg::Lock::Timeout=600 --no-install-recommends qemu-system-arm"]


def test_both_missing_are_installed_each_with_its_options(two_tools):
    setup, run, installs = two_tools
    setup(uid=0)
    r = run("arm-none-eabi-gcc", "qemu-system-arm")
    assert r.returncode == 0, r.stderr
    assert installs() == ["install -y -qq -o DPkg::Lock::Timeout=600 gcc-arm-none-eabi",  # newlib is a recommend
                          "install -y -qq -o DPkg::Lock::Timeout=600 --no-install-recommends qemu-system-arm"]
    assert run("arm-none-eabi-gcc", "qemu-system-arm").stdout == ""  # now there: nothing to do


def test_not_root_names_every_missing_tool_in_one_line(two_tools):
    setup, run, installs = two_tools
    setup(uid=1000)
    r = run("arm-none-eabi-gcc", "qemu-system-arm")
    assert r.returncode == 1 and installs() == [] and r.stdout == ""
    assert r.stderr == ("check_device_build: arm-none-eabi-gcc and qemu-system-arm are missing: install the Debian "
                        "packages gcc-arm-none-eabi qemu-system-arm as root (sudo apt-get install -y gcc-arm-none-eabi "
                        "&& sudo apt-get install -y --no-install-recommends qemu-system-arm), then run make test again\n")
    setup(uid=1000, have=("arm-none-eabi-gcc",))
    assert run("arm-none-eabi-gcc", "qemu-system-arm").stderr == (
        "check_device_build: qemu-system-arm is missing: install the Debian package qemu-system-arm as root "
        "(sudo apt-get install -y --no-install-recommends qemu-system-arm), then run make test again\n")
    assert run().returncode == 0  # the default is the cross compiler alone (check_device_build.sh)
