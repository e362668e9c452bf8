"""The benchmark's baseline is a fair one: RK45 on the same equations and input reaches the
exact solution as its tolerance tightens (timings themselves live in scripts/bench.py)."""

import numpy as np

from twin.engines.exact import exact_rotor, unbalance, wrench_to_dof
from twin.model.case import load_case
from twin.studies.benchmark import bench_forces, max_rel_error, rk45


def test_rk45_baseline_converges_to_the_exact_solution():
    case = load_case("uprm", {"simulation": {"duration_s": 0.02}, "spindle": {"unbalance_um": 0.5}})
    forces = bench_forces(case)
    n = case.n_steps
    exact = exact_rotor(case).response(case.dt * np.arange(n + 1), np.zeros(10),
                                       wrench_to_dof(forces.force[:n], forces.moment[:n]), unbalance(case))[:, :5]
    loose = max_rel_error(rk45(case, forces, 1e-6), exact)
    tight = max_rel_error(rk45(case, forces, 1e-9), exact)
    assert tight < 1e-6 < loose < 1e-2


def test_targets_are_read_in_their_sense():
    from twin.studies.benchmark import against_targets

    found = against_targets({"exact": {"rtf": 500.0}, "sweep": {"table_6_3_s": 5.1}, "startup": {"help_s": 0.4}})
    assert found["exact.rtf"]["met"] and found["startup.help_s"]["met"]
    assert not found["sweep.table_6_3_s"]["met"]
    assert "twin.rtf" not in found  # not measured: not reported as met or missed
