"""The firmware builds for the ATmega328P within its budgets, and the plain-C host tests pass."""

from __future__ import annotations

import re
import subprocess

from sitl.link.simavr_bridge import BUILD_DIR, FIRMWARE_DIR, elf_path

FLASH_BYTES = 32 * 1024
RAM_BUDGET_BYTES = 1536  # of the 2 KB SRAM; the rest is stack


def _sizes(elf) -> tuple[int, int]:
    out = subprocess.run(["avr-size", "--format=berkeley", str(elf)], capture_output=True, text=True, check=True)
    text, data, bss = (int(v) for v in out.stdout.splitlines()[-1].split()[:3])
    return text + data, data + bss


def test_three_boards_fit_the_chip(firmware_built) -> None:
    for board in ("node", "flgw", "glgw"):
        flash, ram = _sizes(elf_path(board))
        assert 1000 < flash <= FLASH_BYTES, f"{board}: flash {flash} B"
        assert 0 < ram <= RAM_BUDGET_BYTES, f"{board}: static RAM {ram} B"
        assert (BUILD_DIR / "avr" / f"{board}.hex").read_text().startswith(":")


def test_budget_check_fails_the_build_when_exceeded(firmware_built) -> None:
    proc = subprocess.run(["make", "-s", "-C", str(FIRMWARE_DIR), "budget", "FLASH_MAX=4000"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode != 0
    assert "OVER BUDGET: build/avr/flgw.elf" in proc.stdout
    ok = subprocess.run(["make", "-s", "-C", str(FIRMWARE_DIR), "budget"], capture_output=True, text=True, check=False)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert len(re.findall(r"budget build/avr/\w+\.elf: flash \d+ / 32768 B", ok.stdout)) == 3


def test_host_unit_tests_pass(firmware_built) -> None:
    made = subprocess.run(["make", "-s", "-C", str(FIRMWARE_DIR), "test"], capture_output=True, text=True,
                          check=False)
    assert made.returncode == 0, made.stdout + made.stderr  # (else a stale binary would be run below)
    proc = subprocess.run([str(BUILD_DIR / "host" / "test_firmware")], capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    m = re.search(r"host tests: (\d+) checks, (\d+) failed", proc.stdout)
    assert m is not None and int(m.group(1)) > 500 and int(m.group(2)) == 0, proc.stdout
    for suite in ("lora_math", "sx1278", "nmea", "wire", "apps", "app_faults", "watchdog"):
        assert re.search(rf"suite {suite}\s+\d+ checks, 0 failed", proc.stdout), suite
