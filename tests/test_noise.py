"""The pressure sensor's noise: counter-based Gaussian draws, repeatable through FMU states."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmi_host import ROOT, load

from pncw_cosim.master import run_scenario
from pncw_cosim.params import default_parameters
from pncw_cosim.physics.controller import PressureController
from pncw_cosim.physics.noise import gaussian, uniform

ACTIVE = ROOT / "scenarios" / "active.toml"


def test_the_draws_are_standard_normal():
    draws = np.array([gaussian(3, n) for n in range(40_000)])
    # mean and variance of 40 000 N(0, 1) draws: standard errors 0.005 and 0.007
    assert abs(draws.mean()) < 0.025 and abs(draws.var() - 1.0) < 0.035
    assert abs(np.mean(np.abs(draws) < 1.0) - math.erf(1 / math.sqrt(2))) < 0.01
    assert abs(np.corrcoef(draws[:-1], draws[1:])[0, 1]) < 0.02  # successive draws


def test_a_draw_is_a_function_of_seed_and_counter():
    assert gaussian(7, 12345) == gaussian(7, 12345)
    assert gaussian(7, 12345) != gaussian(8, 12345) != gaussian(7, 12346)
    seeds = np.array([[uniform(s, n) for n in range(2000)] for s in (1, 2)])
    assert abs(np.corrcoef(seeds)[0, 1]) < 0.08 and seeds.min() > 0.0 and seeds.max() < 1.0


def test_the_controller_reads_the_noisy_sensor():
    p = default_parameters().replace(sigma_p=2000.0, q_p=0.0)
    ctrl = PressureController(p, "fsmc", noise_seed=5)
    ctrl.reset(p.P_d, p.z_top)
    readings = []
    for _ in range(400):
        ctrl.sample(p.P_d, p.z_top)
        readings.append(ctrl.state.last["S"])
    assert np.std(readings) == pytest.approx(2000.0, rel=0.15)
    assert readings[:3] == pytest.approx([2000.0 * gaussian(5, n) for n in range(3)], abs=1e-6)


def test_a_noisy_run_repeats_exactly_and_through_a_restored_state(fmus):
    inst = load(fmus["FuzzySMC"], "noisy")
    inst.initialise(sigma_p=1500.0, noise_seed=11)
    commands = []
    for k in range(30):
        inst.set(P_b=3.2e5, z=0.19)
        inst.step(1e-2)
        commands.append(inst.get("u"))
        if k == 9:
            saved = inst.fmu.getFMUstate()
    again = []
    inst.fmu.setFMUstate(saved)
    inst.time = 0.1
    for _ in range(20):
        inst.set(P_b=3.2e5, z=0.19)
        inst.step(1e-2)
        again.append(inst.get("u"))
    assert again == commands[10:] and len(set(commands)) > 5  # the noise moves the command


def test_the_co_simulation_with_noise_is_repeatable(fmu_dir):
    overrides = {"ctrl.sigma_p": 1000.0, "ctrl.noise_seed": 3}
    first = run_scenario(ACTIVE, fmu_dir=fmu_dir, overrides=overrides)
    second = run_scenario(ACTIVE, fmu_dir=fmu_dir, overrides=overrides)
    quiet = run_scenario(ACTIVE, fmu_dir=fmu_dir)
    np.testing.assert_array_equal(first["plant.P_b"], second["plant.P_b"])
    assert not np.array_equal(first["plant.P_b"], quiet["plant.P_b"])
